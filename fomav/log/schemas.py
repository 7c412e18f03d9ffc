"""JSON Schemas of every channel in a fomav log.

Three families, all encoding ``jsonschema`` with ``json`` messages:

* ``mavlink.NAME``: one per MAVLink message type, generated from pymavlink's
  field definitions (names, C types, array lengths, units, enums), so Foxglove
  and ``jsonschema`` know every field without a hand-written list.
* ``foxglove.*``: Foxglove's published well-known schemas, shipped unchanged in
  ``foxglove_schemas/`` (see its README for provenance and licence).
* ``fomav.*``: the flight controller's own records (controller internals,
  estimator, truth, timing...), documented in ``docs/log.md``.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as _mav

_FOXGLOVE_DIR = Path(__file__).with_name("foxglove_schemas")
FOXGLOVE_NAMES = ("PoseInFrame", "FrameTransform", "LocationFix", "Log")

# C type -> (minimum, maximum) for MAVLink's integer types.
_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint8_t_mavlink_version": (0, 2**8 - 1),
}
# NaN is MAVLink's "unknown" for floats and JSON has no NaN: it is logged as null.
_FLOAT = {"type": ["number", "null"]}

HEADER_FIELDS = ("_sysid", "_compid")
"""Keys added to every decoded MAVLink message: the sender's system and component."""


def _scalar_schema(ctype: str) -> dict[str, Any]:
    if ctype in ("float", "double"):
        return dict(_FLOAT)
    lo, hi = _INT_RANGES[ctype]
    return {"type": "integer", "minimum": lo, "maximum": hi}


def _field_schema(ctype: str, length: int, unit: str, enum: str, display: str) -> dict[str, Any]:
    if ctype == "char":
        out: dict[str, Any] = {"type": "string"}
        if length:
            out["maxLength"] = length
    elif length:
        item = _scalar_schema(ctype)
        out = {"type": "array", "items": item, "minItems": length, "maxItems": length}
    else:
        out = _scalar_schema(ctype)
    notes = [f"{ctype}[{length}]" if length else ctype]
    if unit:
        notes.append(f"[{unit}]")
    if enum:
        notes.append(f"enum {enum}" + (" (bitmask)" if display == "bitmask" else ""))
    out["description"] = " ".join(notes)
    return out


@cache
def mavlink_schema(msgid: int) -> dict[str, Any]:
    """The JSON Schema of MAVLink message ``msgid`` (common dialect), from pymavlink."""
    cls = _mav.mavlink_map[msgid]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    units = getattr(cls, "fieldunits_by_name", {})
    enums = getattr(cls, "fieldenums_by_name", {})
    displays = getattr(cls, "fielddisplays_by_name", {})
    props: dict[str, Any] = {
        "_sysid": {"type": "integer", "minimum": 0, "maximum": 255,
                   "description": "MAVLink header: sender system id"},
        "_compid": {"type": "integer", "minimum": 0, "maximum": 255,
                    "description": "MAVLink header: sender component id"},
    }
    for name, ctype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        props[name] = _field_schema(
            ctype, lengths[name], units.get(name, ""), enums.get(name, ""), displays.get(name, "")
        )
    doc = " ".join((cls.__doc__ or "").split())
    return {
        "title": f"mavlink.{cls.msgname}",
        "description": f"MAVLink {cls.msgname} (id {msgid}): {doc}",
        "type": "object",
        "properties": props,
        "required": list(cls.fieldnames),
    }


@cache
def foxglove_schema(name: str) -> dict[str, Any]:
    """Foxglove's published JSON Schema ``foxglove.NAME`` (one of :data:`FOXGLOVE_NAMES`)."""
    with open(_FOXGLOVE_DIR / f"{name}.json", encoding="utf-8") as f:
        return json.load(f)


def _vec(n: int, what: str) -> dict[str, Any]:
    return {"type": "array", "items": _FLOAT, "minItems": n, "maxItems": n, "description": what}


def _num(what: str) -> dict[str, Any]:
    return {**_FLOAT, "description": what}


def _obj(title: str, doc: str, props: dict[str, Any], extra_numbers: bool = False) -> dict:
    out: dict[str, Any] = {
        "title": title,
        "description": doc,
        "type": "object",
        "properties": props,
        "required": list(props),
    }
    if extra_numbers:
        out["additionalProperties"] = {"type": ["number", "integer", "boolean", "null"]}
    return out


MAVLINK_RAW = _obj(
    "fomav.MavlinkRaw",
    "One MAVLink frame exactly as sent or received, base64; replay re-sends these bytes.",
    {"frame": {"type": "string", "contentEncoding": "base64",
               "description": "the whole frame, STX to CRC (and signature)"}},
)

# fomav's own records. Frames: the paper's world NWU z-up and body FLU, SI units,
# ZYX Euler (phi, theta, psi) in rad, as everywhere inside the controller.
FOMAV_SCHEMAS: dict[str, dict[str, Any]] = {
    "fomav.MavlinkRaw": MAVLINK_RAW,
    "fomav.Reference": _obj("fomav.Reference", "Desired flat output (world NWU).", {
        "pos": _vec(3, "x_d, y_d, z_d [m]"),
        "vel": _vec(3, "[m/s]"),
        "acc": _vec(3, "[m/s^2]"),
        "yaw": _num("psi_d [rad]"),
        "yaw_rate": _num("[rad/s]"),
        "yaw_acc": _num("[rad/s^2]"),
    }),
    "fomav.VehicleState": _obj("fomav.VehicleState", "Estimator output (world NWU, body FLU).", {
        "pos": _vec(3, "[m]"),
        "vel": _vec(3, "[m/s]"),
        "acc": _vec(3, "world acceleration [m/s^2]"),
        "euler": _vec(3, "phi, theta, psi [rad]"),
        "euler_rate": _vec(3, "[rad/s]"),
        "euler_acc": _vec(3, "[rad/s^2]"),
        "omega_r": _num("relative rotor speed Omega_r [rad/s]"),
    }),
    "fomav.Truth": _obj("fomav.Truth", "Simulator ground truth (HIL_STATE_QUATERNION, "
                        "converted to world NWU / body FLU).", {
        "pos": _vec(3, "[m]"),
        "vel": _vec(3, "[m/s]"),
        "euler": _vec(3, "phi, theta, psi [rad]"),
        "rates": _vec(3, "body rates p, q, r (FLU) [rad/s]"),
    }),
    "fomav.Control": _obj("fomav.Control", "One controller step: output and named internals "
                          "(e_x, S_x, sigma_x, U0_x, U1_x... per channel) as extra keys.", {
        "thrust": _num("collective thrust U1 [N]"),
        "torque": _vec(3, "body torques U2, U3, U4 [N m]"),
        "attitude_target": _vec(3, "phi_d, theta_d, psi_d [rad]"),
    }, extra_numbers=True),
    "fomav.Motors": _obj("fomav.Motors", "Motor commands as sent (0..1) and saturation.", {
        "commands": {"type": "array", "items": _FLOAT, "description": "normalised 0..1"},
        "saturated": {"type": "array", "items": {"type": "boolean"},
                      "description": "command clipped at a rotor limit"},
    }),
    "fomav.Disturbance": _obj("fomav.Disturbance", "Disturbance applied by the simulator "
                              "(paper frame).", {
        "force": _vec(3, "world force [N]"),
        "torque": _vec(3, "body torque [N m]"),
    }),
    "fomav.LoopTiming": _obj("fomav.LoopTiming", "Control loop timing (wall clock).", {
        "period": _num("time since the previous step [s]"),
        "jitter": _num("period minus nominal period [s]"),
        "compute": _num("time spent in the step [s]"),
        "deadline_misses": {"type": "integer", "minimum": 0, "description": "cumulative"},
    }),
    "fomav.ParamChange": _obj("fomav.ParamChange", "A parameter's value (at start and on "
                              "every change); replay answers PARAM_REQUEST_* from these.", {
        "name": {"type": "string", "maxLength": 16},
        "value": {"type": "number"},
        "type": {"type": "integer", "minimum": 1, "maximum": 10,
                 "description": "MAV_PARAM_TYPE"},
    }),
}


def infer_schema(name: str, obj: dict[str, Any]) -> dict[str, Any]:
    """A permissive schema for an ad-hoc record: the first object's keys and JSON types."""
    props = {k: {"type": _json_type(v)} for k, v in obj.items()}
    return {"title": name, "type": "object", "properties": props}


def _json_type(v: Any) -> str | list[str]:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return ["number", "null"]
    if isinstance(v, str):
        return "string"
    if isinstance(v, dict):
        return "object"
    if isinstance(v, list | tuple):
        return "array"
    return ["number", "string", "boolean", "object", "array", "null"]


def encode_schema(schema: dict[str, Any]) -> bytes:
    """Schema bytes as stored in the MCAP ``Schema`` record."""
    return json.dumps(schema, separators=(",", ":")).encode()
