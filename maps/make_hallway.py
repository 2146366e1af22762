#!/usr/bin/env python3
"""Draws maps/hallway.pgm + hallway.yaml: our 30 x 20 m building floor at 5 cm per cell.

Corridors 2 m wide form a grid with six intersections; two rooms open onto the corridors
through 1 m doorways; a pillar stands in one corridor and a dead end closes another; an
alcove and a niche break the plan's near point symmetry (with it, no filter can tell the
south corridor from the north one, which global localisation showed). Walls
are 15 cm thick lines around the free space; the rest is unknown, as a SLAM tool leaves it.
Run it again to regenerate the files (python3 maps/make_hallway.py).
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
print("wrote hallway.pgm (%d x %d) and hallway.yaml" % (W, H))
