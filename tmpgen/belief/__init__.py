"""The belief stage: per-edge EKF tables on a roadmap (:mod:`.belief`, on the numpy-only
library ``tmpgen.attachments``) and the collision chance rows (:mod:`.chance`).  Imports only the
roadmap and scenario stages, the attachments and the core modules (tests/test_imports.py)."""
