"""The scale stage: parameter sweeps over scenarios (:mod:`.sweep`), on a Dask cluster or
locally (:mod:`.cluster`).  The top of the library: it may import every stage below it
(tests/test_imports.py); only the CLI imports it."""
