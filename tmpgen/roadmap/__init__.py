"""The roadmap stage: the graph of poses and edges (:mod:`.roadmap`) and the potential-field
RRT that samples it on a scenario's map (:mod:`.sampling`).  Imports only the scenario stage and
the core modules (tests/test_imports.py)."""
