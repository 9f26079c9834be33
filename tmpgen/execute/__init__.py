"""The execute stage: a plan driven closed loop with replanning (:mod:`.replan`; the open-loop
runs are the check stage's :mod:`tmpgen.check.execution`).  Imports the report, the pipeline's
stages below it and the core modules, never scale (tests/test_imports.py)."""
