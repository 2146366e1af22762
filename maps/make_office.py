#!/usr/bin/env python3
"""Draws maps/office.pgm + office.yaml: a second floor, 26 x 18 m at 5 cm per cell, laid out
unlike the hallway so that nothing tuned on one is tuned on the other.

A lobby (a column by its north wall) opens through a 2 m entrance onto a wide west corridor; a ring of
corridors of three widths (2.4, 2.0 and 1.8 m) runs round the floor, a cross corridor and a
short link cut through it, and two offices open through 1 m doorways. Walls are 15 cm thick
lines round the free space; the rest is unknown, as a SLAM tool leaves it.

Only the map is drawn here. Its decision points (office.decisions.yaml) were drafted from
the map by `decisions draft maps/office.yaml` and completed by hand (docs/your-building.md),
as they would be for a building of your own. Run again to regenerate the map:
python3 maps/make_office.py
"""
import os

RES = 0.05
W, H = 520, 360  # 26 m x 18 m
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


# (x0, y0, x1, y1) in metres.
carve(6.0, 2.0, 8.4, 16.0)     # west corridor, 2.4 m
carve(6.0, 2.0, 24.0, 3.8)     # south corridor, 1.8 m
carve(6.0, 14.2, 24.0, 16.0)   # north corridor, 1.8 m
carve(22.0, 2.0, 24.0, 16.0)   # east corridor, 2.0 m
carve(8.4, 8.0, 22.0, 10.0)    # cross corridor, 2.0 m
carve(14.0, 10.0, 15.8, 14.2)  # the link north from the cross corridor, 1.8 m
carve(1.0, 6.0, 5.6, 12.0)     # the lobby
carve(5.6, 8.0, 6.0, 10.0)     # its 2 m entrance
carve(10.0, 4.6, 13.0, 7.4)    # office A, south of the cross corridor
carve(11.0, 3.8, 12.0, 4.6)    #   its doorway onto the south corridor
carve(17.0, 10.8, 21.0, 13.4)  # office B, north of the cross corridor
carve(18.5, 10.0, 19.5, 10.8)  #   its doorway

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
block(2.8, 11.3, 3.3, 11.8)    # a 50 cm column in the lobby, near its north wall

here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "office.pgm"), "wb") as f:
    f.write(b"P5\n# seeing-eye office floor, drawn by maps/make_office.py\n%d %d\n255\n" % (W, H))
    for r in reversed(range(H)):  # the file's first row is the top of the map
        f.write(bytes(grid[r]))
with open(os.path.join(here, "office.yaml"), "w") as f:
    f.write("image: office.pgm\nmode: trinary\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
