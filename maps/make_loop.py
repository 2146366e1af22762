#!/usr/bin/env python3
"""Draws maps/loop.pgm + loop.yaml: a corridor loop 38 m round its centre line (a 12 x 7 m
rectangle, 2 m wide) with an identical doorway and room every 7 m along its outer wall: the
long, repeated structure real buildings have and that neither the hallway nor the office
has. It checks localisation (`eval localisation --map maps/loop.yaml`): odometry error along
a corridor the scan cannot see, and places that look the same. No decision points: it is not
walked by the guide. Run again to regenerate: python3 maps/make_loop.py
"""
from floorplan import Floor

floor = Floor(440, 340)  # 22 m x 17 m
carve, block = floor.carve, floor.block


# The loop's centre line: (5, 5) -> (17, 5) -> (17, 12) -> (5, 12) -> back; 2 m wide.
X0, Y0, X1, Y1 = 5.0, 5.0, 17.0, 12.0
carve(X0 - 1, Y0 - 1, X1 + 1, Y0 + 1)  # south
carve(X0 - 1, Y1 - 1, X1 + 1, Y1 + 1)  # north
carve(X0 - 1, Y0 - 1, X0 + 1, Y1 + 1)  # west
carve(X1 - 1, Y0 - 1, X1 + 1, Y1 + 1)  # east
# Every 7 m along the centre line from the south-west corner, a 1 m doorway in the outer
# wall and the same 2 x 1.6 m room behind it.
perimeter = 2 * ((X1 - X0) + (Y1 - Y0))
s = 3.5
while s < perimeter:
    if s < X1 - X0:  # south side: rooms below
        x = X0 + s
        carve(x - 0.5, Y0 - 1.4, x + 0.5, Y0 - 1)
        carve(x - 1.0, Y0 - 3.0, x + 1.0, Y0 - 1.4)
    elif s < (X1 - X0) + (Y1 - Y0):  # east side: rooms to the east
        y = Y0 + s - (X1 - X0)
        carve(X1 + 1, y - 0.5, X1 + 1.4, y + 0.5)
        carve(X1 + 1.4, y - 1.0, X1 + 3.0, y + 1.0)
    elif s < 2 * (X1 - X0) + (Y1 - Y0):  # north side: rooms above
        x = X1 - (s - (X1 - X0) - (Y1 - Y0))
        carve(x - 0.5, Y1 + 1, x + 0.5, Y1 + 1.4)
        carve(x - 1.0, Y1 + 1.4, x + 1.0, Y1 + 3.0)
    else:  # west side: rooms to the west
        y = Y1 - (s - 2 * (X1 - X0) - (Y1 - Y0))
        carve(X0 - 1.4, y - 0.5, X0 - 1, y + 0.5)
        carve(X0 - 3.0, y - 1.0, X0 - 1.4, y + 1.0)
    s += 7.0

floor.walls()
floor.write("loop", "seeing-eye corridor loop, drawn by maps/make_loop.py")
