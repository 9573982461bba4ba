"""JSON Schemas of the vsctl-log/1 channels: names, descriptions and the unit of every field."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import orjson

FORMAT = "vsctl-log/1"
NS = 1_000_000_000  # log times are integer nanoseconds
TRIAL_METADATA = "vsctl.trial"
TRUTH_METADATA = "vsctl.truth"

TOPIC_ENCODER = "/rig/encoder"
TOPIC_TORQUE = "/rig/torque"
TOPIC_CAMERA = "/rig/camera"
TOPIC_STATE = "/controller/state"
TOPIC_EVENTS = "/rig/events"
TOPIC_TRUTH = "/sim/truth"  # vsctl extension: simulated rigs only


def _num(desc: str, unit: str) -> dict[str, Any]:
    return {"type": "number", "description": f"{desc} [{unit}]" if unit else desc}


def _int(desc: str) -> dict[str, Any]:
    return {"type": "integer", "description": desc}


def _pair(desc: str, unit: str, item: str = "number", nullable: bool = False) -> dict[str, Any]:
    kind: Any = [item, "null"] if nullable else item
    return {"type": "array", "items": {"type": kind}, "minItems": 2, "maxItems": 2,
            "description": f"{desc} [{unit}]" if unit else desc}


_TICK = _int("control tick since trial start, shared by all control-rate channels")
_T = _num("rig time since trial start", "s")
_J = "[joint 1, joint 2]"
_UV = "[u, v]"


def _object(title: str, description: str, props: dict[str, Any]) -> dict[str, Any]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": description, "type": "object", "properties": props,
            "required": list(props)}


SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    TOPIC_ENCODER: ("vsctl.EncoderSample", _object(
        "vsctl.EncoderSample", "Joint encoders at the control rate", {
            "tick": _TICK, "t": _T,
            "counts": _pair(f"quadrature counts after ×4 decoding {_J}", "counts", "integer"),
            "q": _pair(f"joint angles {_J}", "rad"),
            "qd": _pair(f"the rig's velocity estimate (Euler + Butterworth) {_J}", "rad/s"),
        })),
    TOPIC_TORQUE: ("vsctl.TorqueSample", _object(
        "vsctl.TorqueSample", "Joint torques at the control rate", {
            "tick": _TICK, "t": _T,
            "tau": _pair(f"torque sent to the drives, after saturation {_J}", "N·m"),
            "tau_demand": _pair(f"controller output before saturation {_J}", "N·m"),
            "dac": _pair(f"DAC codes written {_J}", "code", "integer"),
        })),
    TOPIC_CAMERA: ("vsctl.PixelSample", _object(
        "vsctl.PixelSample", "Landmark centroid per camera frame", {
            "frame": _int("camera frame counter"),
            "t": _num("capture time, rig clock, since trial start", "s"),
            "tick": _int("control tick at which the frame reached the controller"),
            "xs": _pair(f"landmark centroid {_UV}; (−1, −1) when not valid", "px"),
            "valid": {"type": "boolean", "description": "landmark found"},
        })),
    TOPIC_STATE: ("vsctl.ControllerState", _object(
        "vsctl.ControllerState", "Controller internals at the control rate", {
            "tick": _TICK, "t": _T,
            "mode": {"type": "string", "description": "pd-init, visual-servo, ..."},
            "xsd": _pair(f"desired image position {_UV}", "px"),
            "xsd_dot": _pair(f"desired visual flow {_UV}", "px/s"),
            "xs_hat": _pair(f"image position the controller used {_UV} (null before the first "
                            "frame)", "px", nullable=True),
            "xs_dot_hat": _pair(f"visual flow the controller used {_UV}", "px/s"),
            "s_sdelta": _pair(f"Ssδ = Ss − Ssd {_UV}", "px/s"),
            "sq_hat": _pair(f"Ŝq = q̇ − q̇r {_J}", "rad/s"),
            "xr_dot": _pair(f"nominal visual reference ẋr {_UV}", "px/s"),
            "theta_hat": {"type": "array", "items": {"type": "number"},
                          "description": "adapted parameters Θ̂ (rigid body, then friction "
                                         "[|q̇1|, 1, |q̇2|, 1] terms) [SI]"},
        })),
    TOPIC_EVENTS: ("vsctl.Event", _object(
        "vsctl.Event", "Things that happened during the trial", {
            "t": _T,
            "level": {"type": "string", "enum": ["info", "warning", "error"],
                      "description": "severity: info, warning or error"},
            "code": {"type": "string", "description": "short identifier, e.g. trial-start"},
            "text": {"type": "string", "description": "human-readable"},
            "data": {"type": ["object", "null"], "description": "optional details"},
        })),
    TOPIC_TRUTH: ("vsctl.SimTruth", _object(
        "vsctl.SimTruth", "Simulated rigs only: the true plant state at each encoder sample "
        "(for scoring analyses; analyses never use it to compute results)", {
            "tick": _TICK, "t": _T,
            "q": _pair(f"true joint angles {_J}", "rad"),
            "qd": _pair(f"true joint velocities {_J}", "rad/s"),
            "z": _pair(f"LuGre bristle deflection {_J}", "rad"),
            "xs": _pair(f"true landmark image position, unrounded {_UV}", "px"),
        })),
}


def schema_bytes(topic: str) -> bytes:
    return orjson.dumps(SCHEMAS[topic][1], option=orjson.OPT_INDENT_2)


# --- read side: what each field must hold --------------------------------------------------

NUMBER, INTEGER, BOOLEAN, STRING, OBJECT = "number", "integer", "boolean", "string", "object"


@dataclass(frozen=True)
class FieldKind:
    """What a decoded field must hold: a scalar ``kind``, or (``items`` set) an array of
    ``length`` (None: any, the same in every message) elements of kind ``items``."""

    kind: str  # number, integer, boolean, string, object (any JSON object or null), array
    items: str | None = None
    length: int | None = None
    nullable: bool = False  # array elements may be null (read as NaN)
    choices: tuple[str, ...] = ()

    def expected(self) -> str:
        if self.items is not None:
            n = f"{self.length} " if self.length else ""
            what = {NUMBER: "numbers", INTEGER: "integers"}.get(self.items, self.items)
            return f"a list of {n}{what}" + (" or nulls" if self.nullable else "")
        if self.choices:
            return "one of " + ", ".join(self.choices)
        return {NUMBER: "a finite number", INTEGER: "an integer", BOOLEAN: "true or false",
                STRING: "a string", OBJECT: "an object or null"}[self.kind]


def _kind(prop: dict[str, Any]) -> FieldKind:
    kind = prop.get("type")
    if kind == "array":
        items = prop.get("items", {}).get("type", NUMBER)
        nullable = isinstance(items, list) and "null" in items
        item = next(t for t in items if t != "null") if isinstance(items, list) else items
        length = prop.get("maxItems") if prop.get("maxItems") == prop.get("minItems") else None
        return FieldKind("array", item, length, nullable)
    if isinstance(kind, list):
        return FieldKind(OBJECT)
    return FieldKind(str(kind), choices=tuple(prop.get("enum", ())))


def field_kinds(topic: str) -> dict[str, FieldKind] | None:
    """The required fields of a vsctl-log/1 channel and what each holds (None: not ours)."""
    entry = SCHEMAS.get(topic)
    if entry is None:
        return None
    props = entry[1]["properties"]
    return {name: _kind(props[name]) for name in entry[1]["required"]}
