"""How much the merge of the chance conditions costs (attachments/chance.py, point 4).

For each scenario: the chance tables with the merge's cover candidates (the default) and without
them (``_COVER_SNAPSHOTS = ()``: only ``sum G_i`` and ``G_top`` with ridges, the merge before the
cover).  Per merged row its value at the reference over the largest member's value there (1 is
no loss; a row above every member cannot be below the largest one), the merge's time, the edges
the constraint leaves usable, and how far a belief meeting every row gets
(:func:`tmpgen.check.precheck.safe_beliefs`: poses reached, the goal's trace if reached).  Prints a
markdown table.  Usage: python benchmarks/bench_chance_merge.py [scenario ...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

import tmpgen.attachments.chance as chance
from tmpgen.compiler.compiler import CompileOptions, compile
from tmpgen.check.precheck import safe_beliefs
from tmpgen.scenario.scenario import load_scenario, resolve_scenario_path

DEFAULT = ("corridor", "corridor_battery", "detour_lanes", "detour_hall", "office")


def _measure(name: str, cover: bool) -> str:
    merge = chance._merge
    losses: list[np.ndarray] = []
    spent = [0.0]

    def timed(V: np.ndarray, inv: np.ndarray, ref: np.ndarray) -> np.ndarray:
        t = time.perf_counter()
        Gm = merge(V, inv, ref)
        spent[0] += time.perf_counter() - t
        G = np.swapaxes(V, 1, 2) @ V
        top = np.zeros(len(ref))
        np.maximum.at(top, inv, np.einsum("sij,sji->s", G, ref[inv]))
        losses.append(np.einsum("kij,kji->k", Gm, ref) / top)
        return Gm

    snaps = chance._COVER_SNAPSHOTS
    chance._merge = timed  # type: ignore[assignment]
    chance._COVER_SNAPSHOTS = snaps if cover else ()
    try:
        c = compile(load_scenario(resolve_scenario_path(name)), options=CompileOptions(flavour="numeric"))
    finally:
        chance._merge, chance._COVER_SNAPSHOTS = merge, snaps  # type: ignore[assignment]
    r = np.concatenate(losses)
    safe = safe_beliefs(c.model, c.roadmap)
    goal = f"{float(np.trace(safe[c.model.goal])):.4f}" if c.model.goal in safe else "not reached"
    q = np.quantile(r, [0.5, 0.9, 0.99])
    return (f"| {name} | {'cover' if cover else 'before'} | {len(r)} | {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f} / {r.max():.3f} "
            f"| {spent[0]:.2f} | {len(c.model.edges)} | {len(safe)} of {len(c.roadmap.nodes)} | {goal} |")


def main(names: list[str]) -> None:
    print("| scenario | merge | rows | row / largest member: median / p90 / p99 / max | merge [s] "
          "| usable edges | poses a safe belief reaches | its goal trace |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        for cover in (False, True):
            print(_measure(name, cover), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or list(DEFAULT))
