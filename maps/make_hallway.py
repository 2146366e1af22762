#!/usr/bin/env python3
"""Draws maps/hallway.pgm + hallway.yaml: our 30 x 20 m building floor at 5 cm per cell.

Corridors 2 m wide form a grid with six intersections; two rooms open onto the corridors
through 1 m doorways; a pillar stands in one corridor and a dead end closes another; an
alcove and a niche break the plan's near point symmetry (with it, no filter can tell the
south corridor from the north one, which global localisation showed). Walls
are 15 cm thick lines around the free space; the rest is unknown, as a SLAM tool leaves it.
Run it again to regenerate the files (python3 maps/make_hallway.py); it also writes the
decision points (hallway.decisions.yaml).
"""
import os

RES = 0.05
W, H = 600, 400  # 30 m x 20 m
FREE, OCC, UNKNOWN = 254, 0, 205

grid = [[UNKNOWN] * W for _ in range(H)]  # grid[row][col], row 0 at y = 0 (bottom)


def cells(x0, y0, x1, y1):
    for r in range(int(round(y0 / RES)), int(round(y1 / RES))):
        for c in range(int(round(x0 / RES)), int(round(x1 / RES))):
            yield r, c


def carve(x0, y0, x1, y1):
    for r, c in cells(x0, y0, x1, y1):
        grid[r][c] = FREE


def block(x0, y0, x1, y1):
    for r, c in cells(x0, y0, x1, y1):
        grid[r][c] = OCC


# Corridors (x0, y0, x1, y1) in metres.
carve(1.0, 9.0, 29.0, 11.0)    # main east-west corridor
carve(1.0, 2.0, 16.0, 4.0)     # south corridor, west half
carve(14.0, 16.0, 29.0, 18.0)  # north corridor, east half
carve(4.0, 2.0, 6.0, 18.0)     # west north-south corridor
carve(14.0, 2.0, 16.0, 18.0)   # middle north-south corridor
carve(24.0, 6.0, 26.0, 18.0)   # east north-south corridor (dead end at y = 6)
# Rooms with 1 m doorways.
carve(7.5, 12.5, 12.5, 16.5)   # meeting room north of the main corridor
carve(9.5, 11.0, 10.5, 12.5)   # its doorway
carve(17.5, 4.5, 23.5, 7.5)    # store room south of the main corridor
carve(21.5, 7.5, 22.5, 9.0)    # its doorway, off-centre
carve(9.0, 4.0, 10.0, 5.5)     # an alcove off the south corridor
carve(26.0, 12.0, 27.5, 14.0)  # a niche off the east corridor

# Walls: unknown cells within 15 cm of free space.
wall = int(round(0.15 / RES))
occ = set()
for r in range(H):
    for c in range(W):
        if grid[r][c] != FREE:
            continue
        for dr in range(-wall, wall + 1):
            for dc in range(-wall, wall + 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < H and 0 <= cc < W and grid[rr][cc] == UNKNOWN:
                    occ.add((rr, cc))
for r, c in occ:
    grid[r][c] = OCC
# A 40 cm pillar in the main corridor, off its centre line.
block(19.8, 10.2, 20.2, 10.6)

here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "hallway.pgm"), "wb") as f:
    f.write(b"P5\n# seeing-eye hallway, drawn by maps/make_hallway.py\n%d %d\n255\n" % (W, H))
    for r in reversed(range(H)):  # the file's first row is the top of the map
        f.write(bytes(grid[r]))
with open(os.path.join(here, "hallway.yaml"), "w") as f:
    f.write("image: hallway.pgm\nmode: trinary\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")

# Decision points (maps/hallway.decisions.yaml): each junction, corner and doorway, with
# its arms. An arm leads to another point or to a goal where the walk ends. Arriving along
# one arm, the exits are: straight on, left (+90 degrees) and right (-90 degrees); where
# only one other arm exists (a corner) it is also what no tug does ("the only way"); where
# there is no straight arm (a T), no exit is given for no tug, so the robot waits there for
# a tug. A way with no arm is a wall: a tug toward it is refused.
E, N, W_, S = 0, 90, 180, -90
POINTS = [
    # id, name, (x, y), radius, {arm direction: target}; a target is an id or (x, y, name).
    (1, "west junction", (5.0, 10.0), 2.0,
     {E: 8, N: (5.0, 17.0, "west corridor, north end"), S: 2, W_: (2.0, 10.0, "main corridor, west end")}),
    (2, "south-west junction", (5.0, 3.0), 2.0,
     {N: 1, E: 3, W_: (2.0, 3.0, "south corridor, west end")}),
    (3, "south-east corner", (15.0, 3.0), 2.0, {W_: 2, N: 4}),
    (4, "centre junction", (15.0, 10.0), 2.0, {W_: 8, E: 10, N: 6, S: 3}),
    (5, "east junction", (25.0, 10.0), 2.0,
     {W_: 10, E: (28.0, 10.0, "main corridor, east end"), N: 7, S: (25.0, 7.0, "east corridor, dead end")}),
    (6, "north-west corner", (15.0, 17.0), 2.0, {S: 4, E: 7}),
    (7, "north-east junction", (25.0, 17.0), 2.0,
     {W_: 6, S: 5, E: (28.0, 17.0, "north corridor, east end")}),
    (8, "meeting room door", (10.0, 10.0), 1.5, {W_: 1, E: 4, N: (10.0, 14.5, "meeting room")}),
    (10, "store room door", (22.0, 10.0), 1.5, {W_: 4, E: 5, S: (21.0, 6.0, "store room")}),
]


def norm(deg):
    return (deg + 180) % 360 - 180


def exit_yaml(target):
    if isinstance(target, int):
        return "{ point: %d }" % target
    x, y, name = target
    return "{ goal: [%.1f, %.1f], name: \"%s\" }" % (x, y, name)


lines = [
    "# Decision points of hallway.yaml, written by make_hallway.py (see crates/occupancy-map/src/decisions.rs",
    "# for the format). Headings in degrees, map frame: 0 east, 90 north, 180 west, -90 south.",
    "map: hallway.yaml",
    "points:",
]
for pid, name, (x, y), radius, arms in POINTS:
    lines += ["  - id: %d" % pid, "    name: \"%s\"" % name, "    position: [%.1f, %.1f]" % (x, y),
              "    radius_m: %.1f" % radius, "    arrivals:"]
    for came_from in arms:
        heading = norm(came_from + 180)
        others = {norm(d): t for d, t in arms.items() if d != came_from}
        exits = {"straight": others.get(norm(heading)), "left": others.get(norm(heading + 90)),
                 "right": others.get(norm(heading - 90))}
        if len(others) == 1 and exits["straight"] is None:
            exits["straight"] = next(iter(others.values()))  # the only way
        lines.append("      - heading_deg: %d" % (180 if heading == -180 else heading))
        for k in ("straight", "left", "right"):
            if exits[k] is not None:
                lines.append("        %s: %s" % (k, exit_yaml(exits[k])))
with open(os.path.join(here, "hallway.decisions.yaml"), "w") as f:
    f.write("\n".join(lines) + "\n")
print("wrote hallway.pgm (%d x %d), hallway.yaml and hallway.decisions.yaml" % (W, H))
