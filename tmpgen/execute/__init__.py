"""The execute stage: a plan driven open loop through sampled noise (:mod:`.simulate`) and closed
loop with replanning (:mod:`.replan`).  Imports the report (its plan and drawing), the pipeline's
stages below it and the core modules, never scale (tests/test_imports.py)."""
