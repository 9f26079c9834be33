"""Hostile inputs: how fast each is refused and how much memory it costs (issue 13).

Each case is a tiny file that used to hang, exhaust memory or flood the terminal.  Every case
runs in a fresh child process (so peak memory is its own) and prints: the case, the first
characters of the one-line error, the wall time and the child's peak RSS.  Run:

    python benchmarks/bench_hostile.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden"
TINY = (GOLDEN / "tiny.yaml").read_text()


def _bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(["x"] * 10) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def cases(d: Path) -> list[tuple[str, str]]:
    (d / "trunc.pgm").write_bytes(b"P5 100")
    (d / "map.yaml").write_text("image: trunc.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    files = {
        "billion laughs (1 kB)": _bomb() + TINY,
        "truncated PGM 'P5 100'": TINY.replace("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: map.yaml"),
        "ros_map: /dev/zero": TINY.replace("  boundary: [[0, 0], [6, 0], [6, 3], [0, 3]]", "  ros_map: /dev/zero"),
        "planning.delta: 1.0e-7": TINY.replace("delta: 1.0", "delta: 1.0e-7"),
        "5000-deep nesting": TINY + "x: " + "[" * 5000 + "]" * 5000 + "\n",
        "sigma0 1e308": TINY.replace("[[0.01, 0, 0]", "[[1.0e+308, 0, 0]"),
        "extends: /etc/passwd": "extends: /etc/passwd\n",
        "900 kB name": TINY.replace("name: tiny", "name: " + "n" * 900_000 + "!"),
    }
    out = []
    for name, text in files.items():
        p = d / (str(len(out)) + ".yaml")
        p.write_text(text)
        out.append((name, str(p)))
    big = d / "big.yaml"
    with big.open("wb") as fh:
        fh.truncate(50 << 20)
    out.append(("50 MB scenario (sparse)", str(big)))
    return out


CHILD = textwrap.dedent("""
    import json, resource, sys, time
    from tmpgen.errors import TmpgenError
    from tmpgen.scenario.scenario import load_scenario
    t0 = time.perf_counter()
    try:
        load_scenario(sys.argv[1])
        msg = "accepted"
    except TmpgenError as exc:
        msg = str(exc)
    print(json.dumps({"s": time.perf_counter() - t0, "msg": msg,
                      "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
""")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        base = json.loads(subprocess.run([sys.executable, "-c", CHILD, str(GOLDEN / "tiny.yaml")],
                                         capture_output=True, text=True, check=True).stdout)
        print(f"baseline: the valid tiny scenario loads in {base['s']:.3f} s, peak RSS {base['rss'] / 1024:.0f} MiB\n")
        print("| input | refused with | seconds | peak RSS [MiB] | message length |")
        print("|---|---|---:|---:|---:|")
        for name, path in cases(d):
            r = subprocess.run([sys.executable, "-c", CHILD, path], capture_output=True, text=True, timeout=120)
            row = json.loads(r.stdout)
            msg = row["msg"].split(": ", 1)[-1]
            print(f"| {name} | {msg[:60].replace('|', '/')} | {row['s']:.3f} | {row['rss'] / 1024:.0f} | "
                  f"{len(row['msg'])} |")


if __name__ == "__main__":
    main()
