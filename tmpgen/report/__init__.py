"""The report stage: a run's figures (:mod:`.report`, :mod:`.simulation`, drawn with
:mod:`.plotting`) and the benchmark tables (:mod:`.bench`, which runs the pipeline).  Imports the
pipeline, solve, check, planners, compile, belief, roadmap and scenario stages and the core modules,
never execute or scale (tests/test_imports.py)."""
