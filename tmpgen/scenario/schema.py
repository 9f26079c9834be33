"""JSON Schema of scenario files (kept beside ``tmpgen.scenario.reader``, whose bounds it uses; see ``docs/scenario.md``)."""

from __future__ import annotations

from typing import Any

from ..limits import VISITS
from .reader import K_SIGMA_MAX, NOISE_MAX, SENSOR_STD


def _num(desc: str, **kw: Any) -> dict[str, Any]:
    return {"type": "number", "description": desc, **kw}


def _vec(n: int, desc: str) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n, "description": desc}


_IDENT = {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_-]*$"}
_POINTS = {"type": "array", "items": _vec(2, "[x, y] in metres"), "minItems": 3}


def json_schema() -> dict[str, Any]:
    obj = lambda props, req=(): {  # noqa: E731
        "type": "object", "properties": props, "required": list(req), "additionalProperties": False}
    required = ["name", "map", "robot", "sensor", "landmarks", "belief", "goal"]
    body = obj({
            "extends": {"type": "string", "description": "base scenario file (relative path); this file "
                        "is deep-merged over it: mappings merged, lists and values replaced"},
            "name": {**_IDENT, "description": "scenario name (a PDDL identifier)"},
            "map": {"type": "object", "additionalProperties": False, "properties": {
                "boundary": {**_POINTS, "description": "outer boundary polygon [m]"},
                "obstacles": {"type": "array", "items": obj({"name": _IDENT, "polygon": _POINTS}, ["polygon"])},
                "ros_map": {"type": "string", "description": "map_server .yaml, relative to the scenario"},
            }},
            "robot": obj({
                "radius": _num("robot radius [m]", exclusiveMinimum=0),
                "speed": _num("real robot speed [m/s], reports only", exclusiveMinimum=0),
                "noise": obj({
                    "trans": _num("variance of delta_trans per metre [m^2/m]", minimum=0, maximum=NOISE_MAX["trans"]),
                    "drift": _num("variance of each rotation per metre [rad^2/m]", minimum=0, maximum=NOISE_MAX["drift"]),
                    "turn": _num("variance of a rotation per rad^2 turned", minimum=0, maximum=NOISE_MAX["turn"]),
                }, ["trans", "drift"]),
            }, ["radius", "noise"]),
            "sensor": obj({
                "range": _num("maximum range [m]", exclusiveMinimum=0),
                "fov_deg": _num("field of view [deg]", exclusiveMinimum=0, maximum=360),
                "range_std": _num("range noise std [m]", minimum=SENSOR_STD[0], maximum=SENSOR_STD[1]),
                "bearing_std_deg": _num("bearing noise std [deg]", minimum=SENSOR_STD[0], maximum=SENSOR_STD[1]),
                "robust": {"type": "boolean", "description": "robust sensing: a measurement counts only where the "
                           "whole robust_k-sigma region of the pose measures it (default false: the "
                           "paper's model, wherever the nominal pose measures it)"},
                "robust_k": {"type": "number", "exclusiveMinimum": 0, "maximum": 10,
                             "description": "robust sensing's confidence per counted measurement as a k of the "
                             "position ellipse (default 2.45: 95 %, the eta promise the execution check "
                             "tests; needs robust: true)"},
            }, ["range", "range_std", "bearing_std_deg"]),
            "landmarks": {"type": "array", "items": obj(
                {"name": _IDENT, "x": _num("x [m]"), "y": _num("y [m]")}, ["name", "x", "y"])},
            "belief": obj({
                "mu0": _vec(3, "initial mean (x, y, theta) [m, m, rad]"),
                "sigma0": {"type": "array", "items": _vec(3, "row"), "minItems": 3, "maxItems": 3,
                           "description": "initial covariance, symmetric positive definite"},
            }, ["mu0", "sigma0"]),
            "goal": _vec(3, "goal pose (x, y, theta)"),
            "visits": {"type": "array", "minItems": 1, "maxItems": VISITS,
                       "description": "a tour: poses the robot must reach, in any order (docs/scenario.md, "
                       "\"Tasks: visits, end\")", "items": obj({
                           "name": {**_IDENT, "description": "the visit's name (its roadmap node)"},
                           "x": _num("x [m]"), "y": _num("y [m]"),
                           "theta": _num("heading at the visit [rad] (default: the arrival heading)"),
                           "eta": _num("trace bound at this visit (default planning.eta)", exclusiveMinimum=0),
                       }, ["name", "x", "y"])},
            "end": {"type": "string", "description": "where a tour ends: goal (default), start, anywhere, "
                    "or a visit's name"},
            "battery": obj({
                "charge": _num("initial charge [%]", minimum=0, maximum=100),
                "k": _num("discharge constant k in d(charge)/dt = -k (c0 - charge)", minimum=0),
                "c0": _num("c0 in the discharge law", exclusiveMinimum=100),
                "threshold": _num("battery_down below this charge [%]", minimum=0, exclusiveMaximum=100),
            }, ["charge"]),
            "safety": obj({
                "k_sigma": _num("collision chance constraint: every planned k-sigma position ellipse "
                                "inside the safe space (default 3)", exclusiveMinimum=0, maximum=K_SIGMA_MAX),
                "probability": _num("the same as the ellipse's position mass 1 - exp(-k^2/2) (instead of "
                                    "k_sigma)", exclusiveMinimum=0, exclusiveMaximum=1),
                "risk": _num("path-level bound on the probability that a run touches a wall (Boole over the "
                             "plan's checkpoints; tmpgen solve raises k_sigma until the plan meets it)",
                             exclusiveMinimum=0, exclusiveMaximum=1),
            }),
            "planning": obj({
                "poses": {"type": "integer", "minimum": 2, "description": "m, sampled poses"},
                "delta": _num("PDDL+ discretisation Delta", exclusiveMinimum=0),
                "dfactor": _num("motion discretisation factor dFactor", exclusiveMinimum=0),
                "horizon": _num("horizon T", exclusiveMinimum=0),
                "eta": _num("trace bound at the goal", exclusiveMinimum=0),
                "seed": {"type": "integer", "minimum": 0},
                "sampler": obj({
                    "step": _num("RRT step [m]", exclusiveMinimum=0),
                    "landmark_poses": {"type": "integer", "minimum": 0,
                                   "description": "landmark-seeing poses before pull turns to push"},
                    "pull": _num("pull fraction toward a landmark", minimum=0, maximum=1),
                    "push": _num("push distance [m]", minimum=0),
                    "field_radius": _num("potential field radius [m]", exclusiveMinimum=0),
                    "connect_radius": _num("roadmap connection radius [m]", exclusiveMinimum=0),
                    "max_iterations": {"type": "integer", "minimum": 1, "description": "RRT iteration cap"},
                    "goal_bias": _num("probability of sampling the goal", minimum=0, maximum=1),
                    "clearance": _num("extra margin beyond the robot radius kept by roadmap nodes and edges [m]", minimum=0),
                    "max_neighbours": {"type": ["integer", "null"], "minimum": 1,
                                       "description": "roadmap: each pose keeps its k nearest free neighbours "
                                       "within connect_radius (a pair stays if either end keeps it; tree "
                                       "edges always stay); null: every free pair within the radius"},
                }),
            }),
        })
    # a file that extends another may leave out anything its base defines
    body["anyOf"] = [{"required": ["extends"]}, {"required": required}]
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "tmpgen scenario", **body}
