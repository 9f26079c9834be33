"""Every numeric scenario field is checked for finiteness at load, naming the file and the field
(issue 22: ``nan`` in the noise reached the PDDL writer as "cannot write a non-finite number")."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tmpgen.errors import ScenarioError
from tmpgen.scenario.scenario import load_scenario

GOLDEN = Path(__file__).resolve().parent / "golden"

#: Every numeric field of a scenario (lists by their first element), as a path into the document.
FIELDS = [
    ("map", "boundary", 1, 0), ("robot", "radius"), ("robot", "speed"), ("robot", "noise", "trans"),
    ("robot", "noise", "drift"), ("robot", "noise", "turn"), ("sensor", "range"), ("sensor", "fov_deg"),
    ("sensor", "range_std"), ("sensor", "bearing_std_deg"), ("landmarks", 0, "x"), ("landmarks", 0, "y"),
    ("belief", "mu0", 0), ("belief", "sigma0", 0, 0), ("goal", 0), ("battery", "charge"), ("battery", "k"),
    ("battery", "c0"), ("battery", "threshold"), ("planning", "delta"), ("planning", "dfactor"),
    ("planning", "horizon"), ("planning", "eta"), ("safety", "k_sigma"),
    *[("planning", "sampler", k) for k in ("step", "pull", "push", "field_radius", "connect_radius", "goal_bias",
                                           "clearance")],
]


def _field(path: tuple) -> str:
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else k)
    return out


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("path", FIELDS, ids=_field)
def test_every_numeric_field_must_be_finite(tmp_path: Path, path: tuple, bad: float) -> None:
    doc = yaml.safe_load((GOLDEN / "tiny.yaml").read_text())
    doc["battery"] = {"charge": 90.0, "k": 0.1, "c0": 101.0, "threshold": 20.0}
    doc["safety"] = {"k_sigma": 3.0}
    doc["planning"]["eta"] = 0.5
    doc["planning"]["sampler"] = {"step": 1.0, "pull": 0.5, "push": 0.5, "field_radius": 2.0, "connect_radius": 3.0,
                                  "goal_bias": 0.05, "clearance": 0.1}
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = bad
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == f"bad.yaml: {_field(path)}: must be finite, got {bad!r}"
