"""Every size bound tmpgen's readers and stages enforce before they read or allocate, in one table.

Inputs are refused with a one-line error naming the file, the field and the value when they pass
one of these bounds, instead of hanging, exhausting memory or flooding the terminal.  The figures
are far above every bundled scenario and every benchmark of ``docs/results.md`` (the largest
bundled case: m = 1000 poses, about 10^5 belief steps); they exist so that a tiny hostile or
mistyped file (``planning.delta: 1e-7``, a YAML alias bomb, ``ros_map: /dev/zero``) fails in
milliseconds.  The reasoning for each:

* file sizes -- a scenario is a few kB (a long obstacle list a few hundred kB); PyYAML parses
  about 0.25 MB/s in pure Python (1.2 MB of points: 4.8 s, measured on the shared 2-core
  machine), so 1 MiB is a few seconds at worst.  Map images: a
  5000 x 5000 occupancy grid (250 m at 5 cm) is 25 Mpx; its float grey levels take 200 MB.
* YAML structure -- aliases let a 1 kB file stand for 10^9 nodes ("billion laughs"); the expanded
  node count is bounded (a realistic file without aliases has far fewer nodes than the bound), and so is
  nesting (PyYAML's composer recurses per level).
* derived sizes -- the belief layer allocates about 0.5 kB per belief step (poses, F, R, W,
  measurement Jacobians), so the total over all edges is bounded to keep it under ~1 GB;
  per-step PDDL objects make a step bound per edge necessary as well.
* messages -- a value quoted in an error is cut to a short excerpt (a 50 MB name, a whole
  ``/etc/passwd`` read as a YAML string, a planner's 300 MB output line).
"""

from __future__ import annotations

#: Scenario YAML files (each file of an ``extends`` chain).
SCENARIO_BYTES = 1024 * 1024
#: ROS map_server ``.yaml`` files.
MAP_YAML_BYTES = 256 * 1024
#: Occupancy-grid images (PGM, PNG) on disk.
IMAGE_BYTES = 128 * 1024 * 1024
#: Occupancy-grid images: width x height.
IMAGE_PIXELS = 25_000_000
#: roadmap.json given to ``tmpgen build --roadmap`` and names.json of a build directory.
JSON_BYTES = 256 * 1024 * 1024
#: Plan files read by ``tmpgen validate`` / ``tmpgen plot``: bytes, lines (comments and blank
#: lines included), and plan lines (actions; a task's own cap is lower: ``tmpgen.plan.step_cap``).
#: A plan of tmpgen's tasks has at most a few thousand actions (the largest bundled task: m = 1000
#: poses); replaying or plotting 10^6 actions took > 300 s and 1.5-2.1 GB.
PLAN_BYTES = 64 * 1024 * 1024
PLAN_LINES = 1_000_000
PLAN_STEPS = 100_000
#: Most ``visits:`` of a tour (issue 27): the exact planner's labels carry the visited set as a bit
#: mask, its work grows with 2^visits.
VISITS = 12
#: PDDL files read by the replay (``tmpgen validate DOMAIN PROBLEM PLAN``).
PDDL_BYTES = 512 * 1024 * 1024
#: YAML: nodes of a document with every alias expanded.
YAML_NODES = 250_000
#: YAML / JSON: nesting depth.
NESTING = 64
#: Sampled poses (planning.poses).
POSES = 100_000
#: Belief steps of one edge: ceil(length / (Delta * dFactor)).
STEPS_PER_EDGE = 10_000
#: Belief steps of all edges together.
TOTAL_STEPS = 2_000_000
#: Whole belief steps in the horizon, floor(T / Delta).
HORIZON_STEPS = 10_000_000
#: Largest magnitude of a map coordinate [m] (poses, points, landmarks, map origin and extent):
#: beyond it lengths, areas and step counts overflow.
COORDINATE = 1e7
#: Characters of a value quoted in an error message.
EXCERPT = 60
#: Characters of a message printed on the terminal (:func:`tmpgen.text.printable`).
MESSAGE_CHARS = 4000
#: Characters of planner output quoted in an error message or result.json.
PLANNER_EXCERPT = 2000
#: Bytes of a planner's stdout (and of its stderr) kept in memory and in enhsp.log: the first
#: eighth and the rest from the end (ENHSP's plan and statistics come last).
PLANNER_OUTPUT_BYTES = 64 * 1024 * 1024

#: ENHSP's Java heap (``-Xmx``) when no ``--memory-mb`` is given: :func:`java_heap_mb`.  The JVM's
#: own default is a quarter of RAM (5.8 GB here), and a task ENHSP cannot ground (lifted
#: numeric files: m = 14, 338 kB of PDDL) filled it for minutes (3.8-5.2 GB) before the timeout,
#: while its ground, staged form (270 kB) solves in under 200 MB.  The heap is
#: ``HEAP_BASE_MB`` plus ``HEAP_PER_INPUT_BYTE`` bytes per byte of domain and problem, at most
#: ``HEAP_RAM_SHARE`` of the memory available (RAM, or the cgroup's limit): the lifted m = 14
#: files then stop with ``memory`` (exit 3) after 37 s at 586 MiB; the ground form keeps a
#: margin of 3.  ``--memory-mb`` (``memory_mb``) sets the heap instead, above the default too.
HEAP_BASE_MB = 256
HEAP_PER_INPUT_BYTE = 1024
HEAP_RAM_SHARE = 0.25


def memory_bytes() -> int | None:
    """The memory this process may use: physical RAM, or the cgroup (v2 or v1) limit when lower;
    None when neither is known."""
    import os

    known: list[int] = []
    try:
        known.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        pass
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as fh:
                text = fh.read(64).strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < 1 << 60:
            known.append(int(text))
    return min(known) if known else None


def java_heap_mb(input_bytes: int, memory: int | None = None) -> int:
    """The default ``-Xmx`` [MiB] for a planner run on ``input_bytes`` of PDDL (see
    :data:`HEAP_BASE_MB`): base plus a per-byte term, clamped to a share of ``memory`` (default
    :func:`memory_bytes`) and never below the base."""
    mb = HEAP_BASE_MB + (max(0, input_bytes) * HEAP_PER_INPUT_BYTE) // (1 << 20)
    memory = memory_bytes() if memory is None else memory
    if memory is not None:
        mb = min(mb, max(HEAP_BASE_MB, int(memory * HEAP_RAM_SHARE) >> 20))
    return int(mb)
