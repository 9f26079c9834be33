"""What an input file may name, and how a file's contents are described in a message.

The path policy (docs/scenario.md, "Paths"): a path written *inside* a file -- a scenario's
``extends:`` and ``map.ros_map:``, the ``image:`` of a map_server ``.yaml``, a sweep grid's
scenarios -- is resolved against the directory of the file that names it and must stay inside
the *root* folder once ``..`` and symbolic links are resolved: the folder of the file the user
ran (the scenario given to ``tmpgen build``, the sweep file), as Docker's build context, Sphinx's
``include`` and Jinja's ``FileSystemLoader`` do.  A file of an ``extends`` chain in a subfolder
may name ``../base.yaml`` as long as that stays inside the root.  Absolute paths and escapes
are refused before anything is opened, so a scenario received from someone else cannot make
tmpgen read (and quote, or copy into a build) ``/etc/passwd`` or ``~/.ssh``.  Paths given on the
command line or to the Python API are the user's own choice and are not restricted.

There is deliberately no opt-out: a file that lives elsewhere (a shared map folder) is copied or
linked *as a directory* beside the scenario -- a symbolic link whose target is outside is refused
like any other escape, so the copy is the way.

Messages never quote raw file text: :func:`describe` names the kind of value a file held
(``a string of 1234 characters``, ``a list of 2 items``), never the value itself.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import InputFileError, excerpt


def resolve_inside(value: str, folder: str | Path, *, root: str | Path | None = None,
                   bundled: Mapping[str, Path] | None = None, what: str = "the scenario's folder") -> Path:
    """The file that ``value`` -- a path written inside a file of ``folder`` -- names, under the
    path policy of this module (``folder``: the directory of the naming file; ``root``: the
    folder everything must stay in, ``folder`` itself by default).

    * A relative path is joined to ``folder``; the result, with ``..`` and symbolic links
      resolved (``os.path.realpath``), must lie inside ``root`` (itself resolved the same way),
      else :class:`~tmpgen.errors.InputFileError`.
    * An absolute path is refused.
    * ``bundled`` (name -> file, e.g. :func:`tmpgen.scenario.resolve.bundled_scenarios`): a bare name
      without a suffix or a separator that is not a file in the folder means the bundled file.

    ``what`` names the root in messages.  The path need not exist (the reader reports a missing file with the file and field it came
    from).  The error's message is the bare reason (``'/etc/passwd' is an absolute path ...``);
    the caller puts the naming file and the field in front of it.
    """
    if not isinstance(value, str) or not value or "\x00" in value:
        raise InputFileError(f"must be a relative path inside {what}, got {excerpt(value)}")
    here = Path(os.path.realpath(folder))
    top = Path(os.path.realpath(folder if root is None else root))
    if bundled is not None and value in bundled and "/" not in value and not Path(value).suffix \
            and not (here / value).is_file():
        return Path(os.path.realpath(bundled[value]))
    if os.path.isabs(value):
        raise InputFileError(f"{excerpt(value)} is an absolute path; paths must be relative and stay inside {what} "
                             "(docs/scenario.md, Paths)")
    target = Path(os.path.realpath(here / value))
    if not _within(target, top):
        lexical = Path(os.path.normpath(here / value))
        how = " (through a symbolic link)" if _within(lexical, top) else ""
        raise InputFileError(f"{excerpt(value)} is outside {what}{how}; paths must be relative and stay inside it "
                             "(docs/scenario.md, Paths)")
    return target


def _within(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def describe(value: Any) -> str:
    """What kind of value a file held, for a message that must not quote it: ``an empty
    document``, ``a string of 40 characters``, ``a list of 2 items``, ``a number``..."""
    if value is None:
        return "an empty document"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return f"a string of {len(value)} character{'s' * (len(value) != 1)}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' * (len(value) != 1)}"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} field{'s' * (len(value) != 1)}"
    return f"a {type(value).__name__}"
