"""Regenerate ``warehouse.pgm`` (run ``python scenarios/maps/_make_warehouse.py``; no import effects).

A 200 x 120 px map_server occupancy grid at 0.1 m/px (20 m x 12 m, origin (-1, -1)): outer walls,
two columns of three shelves, a partition wall at x = 16.5-16.8 m with a 1.2 m door, and an
unknown (grey) patch in the upper-right corner.  Grey levels follow map_server: 0 occupied,
254 free, 205 unknown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

WIDTH, HEIGHT = 200, 120
FREE, OCCUPIED, UNKNOWN = 254, 0, 205


def warehouse() -> np.ndarray:
    """The grid with row 0 at the *bottom* (map coordinates); flip it for the image."""
    g = np.full((HEIGHT, WIDTH), FREE, dtype=np.uint8)
    g[:2, :] = g[-2:, :] = g[:, :2] = g[:, -2:] = OCCUPIED  # outer walls, 0.2 m
    for x0, x1 in ((40, 90), (110, 160)):  # shelves, 5 m x 0.8 m
        for y0 in (25, 55, 85):
            g[y0:y0 + 8, x0:x1] = OCCUPIED
    g[:, 175:178] = OCCUPIED  # partition wall
    g[50:62, 175:178] = FREE  # its door, 1.2 m
    g[100:118, 182:198] = UNKNOWN
    return g


def write_pgm(path: Path, grid: np.ndarray) -> None:
    header = f"P5\n# tmpgen warehouse map, 0.1 m/px\n{grid.shape[1]} {grid.shape[0]}\n255\n".encode()
    path.write_bytes(header + np.flipud(grid).tobytes())


if __name__ == "__main__":
    write_pgm(Path(__file__).with_name("warehouse.pgm"), warehouse())
