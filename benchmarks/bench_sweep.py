"""The sweep floor: a 48-cell sweep serial and on a 2-worker LocalCluster, equal tables, and resume.

    python benchmarks/bench_sweep.py [--sweep benchmarks/sweeps/corridor48.yaml] [--out DIR] [--interrupt-after 12]

Rows:
  serial      tmpgen sweep --serial (the reference table)
  dask        tmpgen sweep --workers 2 (LocalCluster, two worker processes on 127.0.0.1)
  interrupted tmpgen sweep --workers 2, SIGINT once --interrupt-after cells have finished
  resumed     the same command again: reuses the finished cells, runs the rest
Each row: wall time, cells run, and whether the table (without the *_s wall-time columns) equals
the serial one; the resumed row also checks that no finished cell file was rewritten.
"""

from __future__ import annotations

import argparse
import csv
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-c", "from tmpgen.cli import main; main()", "sweep"]


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in csv.DictReader(fh)]


def run(args: list[str]) -> tuple[float, str]:
    t = time.monotonic()
    p = subprocess.run(CLI + args, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return time.monotonic() - t, p.stdout.strip().splitlines()[-1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sweep", default=str(Path(__file__).parent / "sweeps" / "corridor48.yaml"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--interrupt-after", type=int, default=12)
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="bench-sweep-"))
    print(f"{a.sweep} -> {out}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared machine)")
    print("| run | wall s | result | table equals serial |")
    print("|---|---|---|---|")
    t, msg = run([a.sweep, "-o", str(out / "serial"), "--serial", "--no-plot"])
    ref = rows(out / "serial" / "sweep.csv")
    print(f"| serial | {t:.1f} | {msg} | (reference, {len(ref)} rows) |")
    t, msg = run([a.sweep, "-o", str(out / "dask"), "--workers", "2"])
    print(f"| dask, 2 workers | {t:.1f} | {msg} | {rows(out / 'dask' / 'sweep.csv') == ref} |")

    res = out / "resume"
    t0 = time.monotonic()
    proc = subprocess.Popen(CLI + [a.sweep, "-o", str(res), "--workers", "2", "--no-plot"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while proc.poll() is None and len(list((res / "cells").glob("*.json"))) < a.interrupt_after:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in (res / "cells").glob("*.json")}
    print(f"| interrupted (SIGINT) | {time.monotonic() - t0:.1f} | exit {proc.returncode}, {len(before)} cells "
          f"finished: {err.strip().splitlines()[-1] if err.strip() else ''} | - |")
    t, msg = run([a.sweep, "-o", str(res), "--workers", "2"])
    kept = all((res / "cells" / n).stat().st_mtime_ns == m and (res / "cells" / n).read_bytes() == b
               for n, (m, b) in before.items())
    print(f"| resumed, 2 workers | {t:.1f} | {msg}; finished cells untouched: {kept} | "
          f"{rows(res / 'sweep.csv') == ref} |")


if __name__ == "__main__":
    main()
