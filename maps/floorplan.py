"""Drawing helpers for the floor-plan scripts (make_office.py, make_loop.py): a grid of
unknown cells, free rectangles carved into it, walls 15 cm thick round the free space, and
the map_server files. The hallway's script predates it and keeps its own copy."""
import os

RES = 0.05
FREE, OCC, UNKNOWN = 254, 0, 205


class Floor:
    def __init__(self, width_cells, height_cells):
        self.w, self.h = width_cells, height_cells
        self.grid = [[UNKNOWN] * width_cells for _ in range(height_cells)]  # row 0 at y = 0

    def _cells(self, x0, y0, x1, y1):
        for r in range(int(round(y0 / RES)), int(round(y1 / RES))):
            for c in range(int(round(x0 / RES)), int(round(x1 / RES))):
                yield r, c

    def carve(self, x0, y0, x1, y1):
        for r, c in self._cells(x0, y0, x1, y1):
            self.grid[r][c] = FREE

    def block(self, x0, y0, x1, y1):
        for r, c in self._cells(x0, y0, x1, y1):
            self.grid[r][c] = OCC

    def walls(self, thickness_m=0.15):
        """Unknown cells within `thickness_m` of free space become walls."""
        wall = int(round(thickness_m / RES))
        occ = set()
        for r in range(self.h):
            for c in range(self.w):
                if self.grid[r][c] != FREE:
                    continue
                for dr in range(-wall, wall + 1):
                    for dc in range(-wall, wall + 1):
                        rr, cc = r + dr, c + dc
                        if 0 <= rr < self.h and 0 <= cc < self.w and self.grid[rr][cc] == UNKNOWN:
                            occ.add((rr, cc))
        for r, c in occ:
            self.grid[r][c] = OCC

    def write(self, name, comment):
        here = os.path.dirname(os.path.abspath(__file__))
        with open(os.path.join(here, name + ".pgm"), "wb") as f:
            f.write(b"P5\n# %s\n%d %d\n255\n" % (comment.encode(), self.w, self.h))
            for r in reversed(range(self.h)):  # the file's first row is the top of the map
                f.write(bytes(self.grid[r]))
        with open(os.path.join(here, name + ".yaml"), "w") as f:
            f.write("image: %s.pgm\nmode: trinary\nresolution: %s\norigin: [0.0, 0.0, 0.0]\n"
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n" % (name, RES))
