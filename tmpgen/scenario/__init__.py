"""The scenario stage: the YAML file read and checked (:mod:`.scenario`, its JSON Schema
:mod:`.schema`) and its map as shapely geometry (:mod:`.geometry`).  Imports only tmpgen's core
modules (tests/test_imports.py)."""
