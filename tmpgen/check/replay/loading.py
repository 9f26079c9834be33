"""Loading PDDL(+) text through unified-planning's PDDLReader, normalised first: blocks reordered
the way the reader wants them, processes and events named like a predicate renamed."""

from __future__ import annotations

import re
from pathlib import Path

from ...errors import ValidationError

_OP_ORDER = {":action": 1, ":durative-action": 1, ":process": 2, ":event": 3}


def _strip_comments(text: str) -> str:
    return re.sub(r";[^\n]*", "", text)


def _top_blocks(text: str, source: str) -> list[str]:
    """The top-level ``( ... )`` children of the ``(define ...)`` form."""
    start = text.find("(")
    if start < 0:
        raise ValidationError(f"{source}: no '(define ...)' form")
    depth = 0
    begin = -1
    out: list[str] = []
    for j in range(start, len(text)):
        c = text[j]
        if c == "(":
            depth += 1
            if depth == 2:
                begin = j
        elif c == ")":
            if depth == 2:
                out.append(text[begin : j + 1])
            depth -= 1
            if depth == 0:
                return out
    raise ValidationError(f"{source}: unbalanced parentheses")


def _block_head(block: str) -> tuple[str, str]:
    words = block[1:].replace("(", " ( ").replace(")", " ) ").split()
    head = words[0].lower() if words else ""
    name = words[1].lower() if len(words) > 1 and words[1] != "(" else ""
    return head, name


def _normalise_domain(text: str, source: str) -> tuple[str, dict[str, str]]:
    """Reorder a domain for UP's PDDLReader and rename clashing process/event names.

    UP reads actions, then processes, then events (anything else is a ParseException), and
    refuses a process or event named like a predicate or function (VAL's samples do both).
    Processes and events never appear in plans, so renaming them is harmless; the map
    ``new -> original`` is returned to report original names.
    """
    blocks = _top_blocks(_strip_comments(text), source)
    taken: set[str] = set()
    for b in blocks:
        head, _ = _block_head(b)
        if head in (":predicates", ":functions"):
            for m in re.finditer(r"\(\s*([^\s()]+)", b[1:]):
                taken.add(m.group(1).lower())
        elif head in (":action", ":durative-action"):
            taken.add(_block_head(b)[1])
    renames: dict[str, str] = {}
    fixed: list[str] = []
    for b in blocks:
        head, name = _block_head(b)
        if head in (":process", ":event") and name in taken:
            new = f"{name}-{head[1:]}"
            while new in taken:
                new += "-x"
            taken.add(new)
            renames[new] = name
            b = re.sub(rf"^\(\s*{re.escape(head)}\s+{re.escape(name)}", f"({head} {new}", b, flags=re.I)
        fixed.append(b)
    fixed.sort(key=lambda b: _OP_ORDER.get(_block_head(b)[0], 0))
    return "(define " + "\n".join(fixed) + "\n)\n", renames


def load_pddl_text(domain: str, problem: str, *, source: str = "pddl"):
    """Parse PDDL(+) text with unified-planning's PDDLReader (after :func:`_normalise_domain`).

    Returns ``(problem, renames)``.  Raises :class:`ValidationError` naming the source when UP
    cannot read it (e.g. duration inequalities: "Not able to handle duration constraint").
    """
    from unified_planning.io import PDDLReader

    dom, renames = _normalise_domain(domain, source)
    try:
        prob = PDDLReader().parse_problem_string(dom, _strip_comments(problem))
    except Exception as exc:  # UP raises SyntaxError, ParseException, UPException ...
        raise ValidationError(f"{source}: unified-planning cannot read it: {type(exc).__name__}: {exc}") from exc
    return prob, renames


def load_pddl(domain_path: str | Path, problem_path: str | Path):
    """Read a domain and a problem file; see :func:`load_pddl_text`."""
    from ...errors import InputFileError
    from ...fileio import read_text
    from ...limits import PDDL_BYTES

    paths = [Path(domain_path), Path(problem_path)]
    for p in paths:
        if not p.exists():
            raise ValidationError(f"{p}: no such file")
    texts = []
    for p in paths:  # a regular UTF-8 file of bounded size (not /dev/zero, not a binary)
        try:
            texts.append(read_text(p, PDDL_BYTES, "PDDL file"))
        except InputFileError as exc:
            raise ValidationError(f"{p}: {exc}") from None
    return load_pddl_text(texts[0], texts[1], source=f"{paths[0]} + {paths[1]}")
