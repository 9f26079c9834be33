"""Random scenarios nobody tuned: a rectangular hall with axis-aligned blocks and landmarks.

    python benchmarks/random_maps.py SEED [SEED ...] -o DIR     # writes DIR/random_SEED.yaml

``random_scenario(seed)`` returns the scenario as a mapping in the schema of docs/scenario.md
(``tmpgen schema``), so it can be written as YAML and read back by ``tmpgen.load_scenario`` like
any user's file.  The defaults follow the maps of the open issues (16 x 10 m, 1-3 blocks, 3-5
landmarks, m = 40, eta 0.15); start and goal sit in opposite quarters, and nothing is retried
until a plan exists: a map may be infeasible, and a planner must say so.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import yaml


def _free(x: float, y: float, blocks: list[tuple[float, float, float, float]], margin: float) -> bool:
    return all(not (x0 - margin < x < x1 + margin and y0 - margin < y < y1 + margin) for x0, y0, x1, y1 in blocks)


def random_scenario(seed: int, *, width: float = 16.0, height: float = 10.0, blocks: tuple[int, int] = (1, 3),
                    landmarks: tuple[int, int] = (3, 5), poses: int = 40, eta: float = 0.15) -> dict[str, Any]:
    """One random hall (deterministic in ``seed``): blocks of 1-4 m a side away from the walls,
    landmarks on free ground, start in the west quarter and goal in the east quarter."""
    rng = np.random.default_rng([20261222, seed])
    margin = 0.8  # free band kept around blocks for start, goal and landmarks
    placed: list[tuple[float, float, float, float]] = []
    for _ in range(int(rng.integers(blocks[0], blocks[1] + 1))):
        for _try in range(50):
            w, h = rng.uniform(1.0, 4.0, size=2)
            x0, y0 = rng.uniform(1.5, width - 1.5 - w), rng.uniform(1.5, height - 1.5 - h)
            box = (float(x0), float(y0), float(x0 + w), float(y0 + h))
            if all(box[2] + 1.0 < b[0] or b[2] + 1.0 < box[0] or box[3] + 1.0 < b[1] or b[3] + 1.0 < box[1]
                   for b in placed):
                placed.append(box)
                break

    def free_point(x_range: tuple[float, float]) -> tuple[float, float]:
        while True:
            x, y = rng.uniform(*x_range), rng.uniform(0.8, height - 0.8)
            if _free(float(x), float(y), placed, margin):
                return round(float(x), 2), round(float(y), 2)

    lms = [free_point((0.3, width - 0.3)) for _ in range(int(rng.integers(landmarks[0], landmarks[1] + 1)))]
    start, goal = free_point((0.8, 0.25 * width)), free_point((0.75 * width, width - 0.8))
    r = lambda v: round(float(v), 2)  # noqa: E731
    return {
        "name": f"random_{seed}",
        "map": {
            "boundary": [[0, 0], [width, 0], [width, height], [0, height]],
            "obstacles": [{"name": f"block{i}", "polygon": [[r(a), r(b)], [r(c), r(b)], [r(c), r(d)], [r(a), r(d)]]}
                          for i, (a, b, c, d) in enumerate(placed)],
        },
        "robot": {"radius": 0.2, "speed": 0.5, "noise": {"trans": 0.004, "drift": 0.0001, "turn": 0.002}},
        "sensor": {"range": 3.0, "fov_deg": 270, "range_std": 0.05, "bearing_std_deg": 2.0},
        "landmarks": [{"name": f"lm{i}", "x": x, "y": y} for i, (x, y) in enumerate(lms)],
        "belief": {"mu0": [start[0], start[1], 0.0],
                   "sigma0": [[0.0025, 0, 0], [0, 0.0025, 0], [0, 0, 0.0003]]},
        "goal": [goal[0], goal[1], 0.0],
        "planning": {"poses": poses, "delta": 1.0, "dfactor": 1, "horizon": 60, "eta": eta, "seed": seed,
                     "sampler": {"step": 2.0, "connect_radius": 4.0, "clearance": 0.9}},
    }


def write_scenario(seed: int, directory: str | Path, **kwargs: Any) -> Path:
    """``random_scenario(seed, **kwargs)`` written as ``DIRECTORY/random_SEED.yaml``."""
    path = Path(directory) / f"random_{seed}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(random_scenario(seed, **kwargs), sort_keys=False))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("seeds", type=int, nargs="+")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    for s in a.seeds:
        print(write_scenario(s, a.output))


if __name__ == "__main__":
    main()
