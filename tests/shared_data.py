"""Where the project's reference data (``shared/``, beside the checkout) is, if anywhere.

CI and the developers' machines have ``shared/`` next to the repository; a user's clone does not:
VAL's samples then come from the subset in ``tests/data/val-samples``, and the tests that need
anything else from ``shared/`` skip, saying so.  ``TMPGEN_SHARED`` overrides the location.
"""

from __future__ import annotations

import os
from pathlib import Path


def shared_dir() -> Path:
    env = os.environ.get("TMPGEN_SHARED")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "shared"


SHARED = shared_dir()
#: A subset of VAL's PDDL+ samples shipped with the tests (BSD-3-Clause, tests/data/val-samples/LICENSE-VAL).
BUNDLED_VAL_SAMPLES = Path(__file__).resolve().parent / "data" / "val-samples"
#: VAL's samples: the full set in shared/ when present, else the bundled subset.
VAL_SAMPLES = SHARED / "val-samples" if (SHARED / "val-samples" / "expected.tsv").is_file() else BUNDLED_VAL_SAMPLES
