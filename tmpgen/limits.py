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
#: Plan files read by ``tmpgen validate`` / ``tmpgen plot``.
PLAN_BYTES = 64 * 1024 * 1024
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
#: Characters of planner output quoted in an error message or result.json.
PLANNER_EXCERPT = 2000
#: Bytes of a planner's stdout (and of its stderr) kept in memory and in enhsp.log: the first
#: eighth and the rest from the end (ENHSP's plan and statistics come last).
PLANNER_OUTPUT_BYTES = 64 * 1024 * 1024
