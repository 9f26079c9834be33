"""Where the project's reference data (``shared/``, beside the checkout) is, if anywhere.

CI and the developers' machines have ``shared/`` next to the repository; a user's clone does not,
and the tests that need it skip, saying so.  ``TMPGEN_SHARED`` overrides the location.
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
VAL_SAMPLES = SHARED / "val-samples"
