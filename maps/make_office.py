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
from floorplan import Floor

floor = Floor(520, 360)  # 26 m x 18 m
carve, block = floor.carve, floor.block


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

floor.walls()
block(2.8, 11.3, 3.3, 11.8)    # a 50 cm column in the lobby, near its north wall
floor.write("office", "seeing-eye office floor, drawn by maps/make_office.py")
