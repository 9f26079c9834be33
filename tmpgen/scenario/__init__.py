"""The scenario stage: the YAML file read and checked (:mod:`.scenario`; its parts :mod:`.types`,
its readers :mod:`.fields`, :mod:`.reader`, :mod:`.maps` and :mod:`.yamlfile`, its paths, bundled
names and ``extends`` :mod:`.resolve`; its JSON Schema :mod:`.schema`) and its map as shapely
geometry (:mod:`.geometry`).  Imports only tmpgen's core modules (tests/test_imports.py)."""
