"""The schema of every telemetry topic, with the units in the field descriptions.

- ``/iaac/telemetry`` — one message per control cycle, **protobuf** (``iaac.TelemetrySample``):
  the engine's sample (``crates/iaac-engine/src/ring.rs``, ``TelemetrySample``), every number in
  binary. The descriptor (a ``FileDescriptorSet``) carries each field's description, units
  included, as the field's comment. A cycle that used no external force sample has no
  ``force_age_ns`` (a proto3 ``optional`` field: absent, not a sentinel number).
  :class:`SampleCodec` turns a block of samples into messages and back with NumPy: every
  message has the same fixed layout (fixed-width fields), so it costs no per-field Python work.
- every other topic — JSON with a JSON Schema (draft 2020-12): :func:`json_schemas`.

Why protobuf for the cycle's topic and JSON for the rest: at 1 kHz the sample is ~100 numbers a
millisecond; as JSON text a full-precision double costs ~12 bytes compressed against ~7 in
binary, which puts a run over 150 bytes per sample; the other topics are small or decimated and
read best as JSON (the Foxglove ``foxglove.*`` types are recognised by their schema name in
either encoding).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DERIVED_FIELDS",
    "SAMPLE_FIELDS",
    "SAMPLE_SCHEMA_NAME",
    "SampleCodec",
    "SampleField",
    "config_schema",
    "json_schemas",
    "sample_descriptor",
]

#: The name of the sample's protobuf message (the schema name in the file).
SAMPLE_SCHEMA_NAME = "iaac.TelemetrySample"

_TASK = "task frame (= the arm's base frame), order x, y, z, rx, ry, rz"
_WRENCH = "order fx, fy, fz (N), tx, ty, tz (N·m)"


@dataclass(frozen=True)
class SampleField:
    """One field of the telemetry sample: its name (the engine's), NumPy element type, element
    count (0: a scalar), protobuf scalar type and description (with units)."""

    name: str
    dtype: str
    count: int
    proto: str
    description: str


#: The fields of ``/iaac/telemetry``, in the engine's order (``TelemetrySample::LAYOUT``).
SAMPLE_FIELDS: tuple[SampleField, ...] = (
    SampleField("cycle", "<u8", 0, "fixed64", "Deadline index of the cycle (count)."),
    SampleField(
        "time_ns",
        "<u8",
        0,
        "fixed64",
        "The cycle's deadline, ns of bus time since the clock's start: the sample's "
        "time (the message's log time is the run's start, Unix ns, plus this).",
    ),
    SampleField(
        "wake_ns",
        "<u8",
        0,
        "fixed64",
        "When the cycle actually woke, ns of bus time (wake_ns − time_ns: the cycle's "
        "lateness, its jitter).",
    ),
    SampleField(
        "busy_ns",
        "<u8",
        0,
        "fixed64",
        "How long the cycle's work took from wake to this sample, ns.",
    ),
    SampleField(
        "missed",
        "<u4",
        0,
        "fixed32",
        "Deadlines skipped just before this cycle (count; > 0: an overrun).",
    ),
    SampleField(
        "faults",
        "<u4",
        0,
        "fixed32",
        "Fault and warning bits of this cycle (bit mask, iaac._core.FAULT_BITS).",
    ),
    SampleField(
        "q",
        "<f8",
        7,
        "double",
        "Measured joint positions q1 … q7, rad (the drives' position actual values).",
    ),
    SampleField(
        "q_cmd",
        "<f8",
        7,
        "double",
        "Commanded joint positions q1 … q7 (the CSP targets sent), rad.",
    ),
    SampleField(
        "wrench_raw",
        "<f8",
        6,
        "double",
        f"Wrench as read from the F/T sensor, sensor frame, before bias, sign and "
        f"filter; {_WRENCH}.",
    ),
    SampleField(
        "wrench_filtered",
        "<f8",
        6,
        "double",
        f"Wrench after calibration and filter, {_TASK}: the f of the law; "
        f"{_WRENCH}; positive when the tool presses.",
    ),
    SampleField("fd", "<f8", 6, "double", f"Desired wrench fd, {_TASK}; {_WRENCH}."),
    SampleField(
        "ex",
        "<f8",
        6,
        "double",
        f"Admittance offset ex = xr − xd, {_TASK}; m (x, y, z) and rad (rx, ry, rz).",
    ),
    SampleField(
        "xd", "<f8", 6, "double", f"Desired pose xd, {_TASK}; position m, rotation vector rad."
    ),
    SampleField(
        "xr",
        "<f8",
        6,
        "double",
        f"Reference pose xr = xd + ex sent to the inverse kinematics, {_TASK}; "
        "position m, rotation vector rad.",
    ),
    SampleField(
        "statuswords",
        "<u2",
        8,
        "fixed32",
        "CiA 402 statuswords of the seven drives, then the F/T sensor's status word "
        "(16-bit values).",
    ),
    SampleField(
        "force_age_ns",
        "<u8",
        0,
        "fixed64",
        "Age of the external force sample this cycle used (cycle wake − the sample's "
        "stamp), ns. Optional: absent when the cycle used none (the EtherCAT sensor, "
        "or nothing published yet); Recording gives NaN then.",
    ),
    SampleField(
        "phase",
        "<i8",
        0,
        "sfixed64",
        "Task phase of the cycle: −1 before the task started, then the running phase's "
        "index (see /iaac/phase); the number of phases once the task completed; a stop "
        "keeps the phase it interrupted.",
    ),
    SampleField(
        "ke_estimate",
        "<f8",
        6,
        "double",
        "The contact stiffness estimated on each guarded axis, N/m (NaN: no estimate yet, "
        "or the axis is not guarded); " + _TASK + "; as of the gain guard's last check "
        "(every guard.check_period), held between checks.",
    ),
    SampleField(
        "ke_sigma",
        "<f8",
        6,
        "double",
        "The estimate's standard deviation, N/m (NaN as ke_estimate).",
    ),
    SampleField(
        "gains_b",
        "<f8",
        6,
        "double",
        "The damping b in force on each axis this cycle, N·s/m (the law's).",
    ),
    SampleField(
        "gains_ki",
        "<f8",
        6,
        "double",
        "The integral gain ki in force on each axis this cycle, 1/s.",
    ),
    SampleField(
        "oscillation_rms",
        "<f8",
        6,
        "double",
        "The gain guard's oscillation detector: the force error's band RMS on each guarded "
        "axis, N (0 elsewhere), as of the guard's last check.",
    ),
    SampleField(
        "guard_events", "<u4", 0, "fixed32", "The gain guard's changes so far this run (count)."
    ),
    SampleField(
        "ke_confident",
        "<u4",
        0,
        "fixed32",
        "Bit i set: the stiffness estimate on axis i is confident (bit mask).",
    ),
    SampleField(
        "dc_offset_ns",
        "<i8",
        0,
        "sfixed64",
        "DC-synchronous bus: where this cycle's frame passed the reference clock against its "
        "place after SYNC0 (bus.dc_shift), ns, positive late; 0 in free run.",
    ),
)

#: Fields the writer derives for the viewers (a plot of a message path cannot subtract two
#: fields); numbered after the engine's, not read back into :class:`~iaac.run.telemetry.Recording`.
DERIVED_FIELDS: tuple[SampleField, ...] = (
    SampleField(
        "jitter_ns",
        "<i8",
        0,
        "sfixed64",
        "The cycle's lateness wake_ns − time_ns, ns (its jitter; derived by the writer for plots).",
    ),
)

#: The field with no value on some cycles (optional in the schema; the engine's ``u64::MAX``).
_OPTIONAL = "force_age_ns"
_NONE_U64 = np.uint64(2**64 - 1)

_WIRE_TYPES = {"fixed64": 1, "sfixed64": 1, "double": 1, "fixed32": 5}
_WIRE_DTYPES = {"fixed64": "<u8", "sfixed64": "<i8", "double": "<f8", "fixed32": "<u4"}


def _varint(v: int) -> bytes:
    out = bytearray()
    while True:
        b = v & 0x7F
        v >>= 7
        if v:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


@cache
def sample_descriptor() -> bytes:
    """The ``FileDescriptorSet`` of ``iaac.TelemetrySample`` (proto3), with each field's
    description, units included, as its leading comment."""
    # protobuf ships no annotations without its stub package (types-protobuf).
    from google.protobuf import (  # type: ignore[import-untyped, unused-ignore]
        descriptor_pb2 as d,
    )

    fdp = d.FileDescriptorProto(name="iaac/telemetry_sample.proto", package="iaac", syntax="proto3")
    msg = fdp.message_type.add(name="TelemetrySample")
    types = {
        "fixed64": d.FieldDescriptorProto.TYPE_FIXED64,
        "sfixed64": d.FieldDescriptorProto.TYPE_SFIXED64,
        "double": d.FieldDescriptorProto.TYPE_DOUBLE,
        "fixed32": d.FieldDescriptorProto.TYPE_FIXED32,
    }
    loc = fdp.source_code_info.location
    loc.add(
        path=[4, 0],
        span=[0, 0, 0],
        leading_comments=(
            " One control cycle of the iaac engine (crates/iaac-engine/src/ring.rs). SI units; "
            "times in ns of bus time.\n"
        ),
    )
    for i, f in enumerate(SAMPLE_FIELDS + DERIVED_FIELDS):
        fld = msg.field.add(name=f.name, number=i + 1, type=types[f.proto], json_name=f.name)
        if f.count:
            fld.label = d.FieldDescriptorProto.LABEL_REPEATED
        else:
            fld.label = d.FieldDescriptorProto.LABEL_OPTIONAL
        if f.name == _OPTIONAL:
            fld.proto3_optional = True
            fld.oneof_index = 0
        loc.add(path=[4, 0, 2, i], span=[0, 0, 0], leading_comments=f" {f.description}\n")
    msg.oneof_decl.add(name=f"_{_OPTIONAL}")
    return bytes(d.FileDescriptorSet(file=[fdp]).SerializeToString())


class SampleCodec:
    """Engine samples (the structured dtype of ``iaac._core.TELEMETRY_DTYPE``) to
    ``iaac.TelemetrySample`` messages and back.

    Every message has one fixed layout — the fields in order, each a tag and fixed-width
    values (``force_age_ns`` last, so a cycle without it is the same bytes minus its 10) — so a
    block is encoded and decoded by NumPy in a handful of array copies.
    """

    def __init__(self) -> None:
        wire: list[tuple[Any, ...]] = []
        self._tags: list[tuple[str, bytes]] = []
        every = SAMPLE_FIELDS + DERIVED_FIELDS
        order = [f for f in every if f.name != _OPTIONAL] + [
            f for f in every if f.name == _OPTIONAL
        ]
        number = {f.name: i + 1 for i, f in enumerate(every)}
        for f in order:
            wd = _WIRE_DTYPES[f.proto]
            if f.count:
                tag = _varint(number[f.name] << 3 | 2) + _varint(np.dtype(wd).itemsize * f.count)
                wire += [(f"{f.name}.tag", f"V{len(tag)}"), (f.name, wd, (f.count,))]
            else:
                tag = _varint(number[f.name] << 3 | _WIRE_TYPES[f.proto])
                wire += [(f"{f.name}.tag", f"V{len(tag)}"), (f.name, wd)]
            self._tags.append((f"{f.name}.tag", tag))
        self.wire = np.dtype(wire)
        self.size = self.wire.itemsize
        self._optional_size = len(self._tags[-1][1]) + 8
        self._template = np.zeros(1, dtype=self.wire)
        for name, tag in self._tags:
            self._template[name] = np.frombuffer(tag, dtype=f"V{len(tag)}")[0]
        #: The dtype of a decoded sample: the engine's, with force_age_ns in float64 ns (NaN:
        #: none).
        self.dtype = np.dtype(
            [
                (f.name, "<f8" if f.name == _OPTIONAL else f.dtype)
                if not f.count
                else (f.name, f.dtype, (f.count,))
                for f in SAMPLE_FIELDS
            ]
        )

    def encode(self, samples: NDArray[np.void]) -> list[bytes]:
        """One message per sample of the block."""
        n = samples.size
        if n == 0:
            return []
        wire = np.repeat(self._template, n)
        names = samples.dtype.names or ()
        for f in SAMPLE_FIELDS:
            if f.name == _OPTIONAL:
                if f.name in names:
                    src = samples[f.name]
                    has = src != _NONE_U64
                    if src.dtype.kind == "f":
                        has = np.isfinite(src)
                        src = np.where(has, src, 0)
                    wire[f.name] = np.asarray(src).astype("<u8")
                else:
                    has = np.zeros(n, dtype=bool)
            else:
                wire[f.name] = samples[f.name]
        wire["jitter_ns"] = samples["wake_ns"].astype(np.int64) - samples["time_ns"].astype(
            np.int64
        )
        raw = wire.tobytes()
        size, short = self.size, self.size - self._optional_size
        return [
            raw[i * size : i * size + (size if h else short)] for i, h in enumerate(has.tolist())
        ]

    def decode(self, messages: Sequence[bytes]) -> NDArray[np.void]:
        """The samples of a list of messages (each as :meth:`encode` writes it)."""
        n = len(messages)
        out = np.zeros(n, dtype=self.dtype)
        if n == 0:
            return out
        full = bytearray(self.size * n)
        has = np.ones(n, dtype=bool)
        short = self.size - self._optional_size
        for i, m in enumerate(messages):
            if len(m) == self.size:
                full[i * self.size : (i + 1) * self.size] = m
            elif len(m) == short:
                full[i * self.size : i * self.size + short] = m
                has[i] = False
            else:
                raise ValueError(
                    f"a {SAMPLE_SCHEMA_NAME} message of {len(m)} bytes; allowed: "
                    f"{self.size} or {short} (this writer's layout)"
                )
        wire = np.frombuffer(bytes(full), dtype=self.wire)
        for name, tag in self._tags:
            expect = np.frombuffer(tag, dtype=f"V{len(tag)}")[0]
            col = wire[name]
            bad = col != expect
            if name == f"{_OPTIONAL}.tag":
                bad &= has
            if bad.any():
                raise ValueError(
                    f"a {SAMPLE_SCHEMA_NAME} message (number {int(bad.argmax())}) "
                    f"is not in this writer's layout at {name[:-4]!r}"
                )
        for f in SAMPLE_FIELDS:
            if f.name == _OPTIONAL:
                out[f.name] = np.where(has, wire[f.name].astype(np.float64), np.nan)
            else:
                out[f.name] = wire[f.name]
        return out


# --------------------------------------------------------------------------------------------------
# JSON Schemas
# --------------------------------------------------------------------------------------------------

_DRAFT = "https://json-schema.org/draft/2020-12/schema"


def _obj(
    props: Mapping[str, Any],
    required: Sequence[str] | None = None,
    description: str | None = None,
    additional: bool = False,
) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "object",
        "properties": dict(props),
        "required": list(props if required is None else required),
        "additionalProperties": additional,
    }
    if description:
        out["description"] = description
    return out


def _num(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _int(description: str) -> dict[str, Any]:
    return {"type": "integer", "description": description}


def _str(description: str) -> dict[str, Any]:
    return {"type": "string", "description": description}


def _vec(n: int, description: str, nullable: bool = False) -> dict[str, Any]:
    item: dict[str, Any] = {"type": ["number", "null"] if nullable else "number"}
    return {
        "type": "array",
        "items": item,
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


_TIME = _obj(
    {
        "sec": _int("Seconds since the Unix epoch, s."),
        "nsec": {
            "type": "integer",
            "minimum": 0,
            "maximum": 999_999_999,
            "description": "Nanoseconds past sec, ns.",
        },
    },
    description="A time: sec + nsec·1e-9 s since the Unix epoch.",
)
_DURATION = _obj(
    {
        "sec": _int("Seconds, s."),
        "nsec": {
            "type": "integer",
            "minimum": 0,
            "maximum": 999_999_999,
            "description": "Nanoseconds past sec, ns.",
        },
    },
    description="A duration: sec + nsec·1e-9 s (0: forever).",
)
_VEC3 = _obj({k: _num(f"{k}, m.") for k in "xyz"}, description="A vector or a position, m.")
_QUAT = _obj(
    {k: _num(f"{k} component (dimensionless).") for k in "xyzw"},
    description="A rotation as a unit quaternion (x, y, z, w).",
)
_POSE = _obj(
    {"position": _VEC3, "orientation": _QUAT},
    description="A pose: position (m) and orientation (unit quaternion).",
)
_COLOR = _obj(
    {
        k: {"type": "number", "minimum": 0, "maximum": 1, "description": f"{name}, 0 to 1."}
        for k, name in (("r", "red"), ("g", "green"), ("b", "blue"), ("a", "alpha (opacity)"))
    },
    description="An RGBA colour, each component 0 to 1.",
)


def _frame_transforms() -> dict[str, Any]:
    transform = _obj(
        {
            "timestamp": _TIME,
            "parent_frame_id": _str("The parent frame (a link of the URDF, /robot_description)."),
            "child_frame_id": _str("The child frame (the next link)."),
            "translation": {**_VEC3, "description": "Child frame's origin in the parent frame, m."},
            "rotation": {
                **_QUAT,
                "description": "Child frame's orientation in the parent frame (unit quaternion).",
            },
        },
        description="The pose of a child frame in its parent frame at a time.",
    )
    return {
        "$schema": _DRAFT,
        "title": "foxglove.FrameTransforms",
        "description": "The arm's link frames from the measured joints q (decimated): one "
        "transform per URDF joint, parent link → child link.",
        **_obj(
            {
                "transforms": {
                    "type": "array",
                    "items": transform,
                    "description": "The transforms, base to tool.",
                }
            }
        ),
    }


def _scene_update() -> dict[str, Any]:
    arrow = _obj(
        {
            "pose": {**_POSE, "description": "The arrow's tail (m) and direction (its +x axis)."},
            "shaft_length": _num(
                "Shaft length, m (the force's magnitude × the scale in the entity's metadata, m/N)."
            ),
            "shaft_diameter": _num("Shaft diameter, m."),
            "head_length": _num("Head length, m."),
            "head_diameter": _num("Head diameter, m."),
            "color": _COLOR,
        },
        description="An arrow.",
    )
    triangles = _obj(
        {
            "pose": {**_POSE, "description": "Origin of the points' frame in the entity's frame."},
            "points": {
                "type": "array",
                "items": _VEC3,
                "description": "Vertices, three per triangle, m.",
            },
            "color": _COLOR,
            "colors": {
                "type": "array",
                "items": _COLOR,
                "maxItems": 0,
                "description": "Per-vertex colours (none: color is used).",
            },
            "indices": {
                "type": "array",
                "items": {"type": "integer"},
                "maxItems": 0,
                "description": "Vertex indices (none: the points in order).",
            },
        },
        description="A triangle list.",
    )
    line = _obj(
        {
            "type": {
                "type": "integer",
                "enum": [0, 1, 2],
                "description": "0 line strip, 1 line loop, 2 line list.",
            },
            "pose": {**_POSE, "description": "Origin of the points' frame in the entity's frame."},
            "thickness": _num("Line thickness, m (scale_invariant false)."),
            "scale_invariant": {
                "type": "boolean",
                "description": "true: thickness in pixels, not m.",
            },
            "points": {"type": "array", "items": _VEC3, "description": "The points, m."},
            "color": _COLOR,
            "colors": {
                "type": "array",
                "items": _COLOR,
                "maxItems": 0,
                "description": "Per-point colours (none: color is used).",
            },
            "indices": {
                "type": "array",
                "items": {"type": "integer"},
                "maxItems": 0,
                "description": "Point indices (none: the points in order).",
            },
        },
        description="A line.",
    )
    kv = _obj({"key": _str("Key."), "value": _str("Value.")}, description="A metadata pair.")
    empty = {"type": "array", "maxItems": 0, "description": "Not used (always empty)."}
    entity = _obj(
        {
            "timestamp": _TIME,
            "frame_id": _str("The frame the primitives are in (base_link: the task frame)."),
            "id": _str("The entity's id: wrench, or surface."),
            "lifetime": _DURATION,
            "frame_locked": {
                "type": "boolean",
                "description": "Whether the entity moves with its frame.",
            },
            "metadata": {
                "type": "array",
                "items": kv,
                "description": "What the entity shows, and the arrows' scale in m/N.",
            },
            "arrows": {
                "type": "array",
                "items": arrow,
                "description": "The measured force f (first) and the desired fd, drawn at "
                "the tool tip, task frame; the force the surface applies "
                "to the probe.",
            },
            "lines": {"type": "array", "items": line, "description": "The surface's profile."},
            "triangles": {
                "type": "array",
                "items": triangles,
                "description": "The surface, as triangles.",
            },
            "cubes": empty,
            "spheres": empty,
            "cylinders": empty,
            "texts": empty,
            "models": empty,
        },
        description="A scene entity.",
    )
    deletion = _obj(
        {
            "timestamp": _TIME,
            "type": {"type": "integer", "enum": [0, 1], "description": "0: the entity id, 1: all."},
            "id": _str("The entity to delete."),
        },
        description="A deletion.",
    )
    return {
        "$schema": _DRAFT,
        "title": "foxglove.SceneUpdate",
        "description": "Scene entities for Foxglove's 3D panel.",
        **_obj(
            {
                "deletions": {
                    "type": "array",
                    "items": deletion,
                    "description": "Entities to delete (none).",
                },
                "entities": {
                    "type": "array",
                    "items": entity,
                    "description": "Entities to add or replace.",
                },
            }
        ),
    }


def _event_schema() -> dict[str, Any]:
    gains = _obj(
        {
            "m": _num("Admittance mass m, kg (N·s²/m)."),
            "b": _num("Damping b, N·s/m."),
            "k": _num("Stiffness k, N/m."),
            "ki": _num("Integral gain ki, 1/s."),
            "u_max": {
                "type": ["number", "null"],
                "description": "Saturation of ef + ki∫ef, N (null: none).",
            },
        },
        description="The axis' new gains.",
    )
    props = {
        "kind": {
            "type": "string",
            "enum": [
                "set_force",
                "set_gains",
                "start",
                "pause",
                "stop",
                "shutdown",
                "signal",
                "can_bad_frames",
                "emergency",
            ],
            "description": "What happened: a control API command (set_force, set_gains, "
            "start, pause, stop, shutdown), a signal, bad CAN frames "
            "counted, or a device's CoE emergency (ETG.1000.6 §5.6.4).",
        },
        "at_ns": _int("When, ns of bus time (the newest sample's time when it was recorded)."),
        "fd": _vec(6, f"The constant desired wrench set, {_TASK}; {_WRENCH}."),
        "profile": {
            "type": "object",
            "description": "The fd profile set (the profile specification of docs/api.md; N, s).",
        },
        "axis": {
            "type": "string",
            "enum": ["x", "y", "z", "rx", "ry", "rz"],
            "description": "The task axis it applies to.",
        },
        "gains": gains,
        "source": {
            "type": "string",
            "enum": ["api", "duration", "signal"],
            "description": "Who asked for the stop or shutdown.",
        },
        "signal": _str("The signal's name (SIGINT, SIGTERM)."),
        "bad": {
            "type": "object",
            "additionalProperties": {"type": "integer"},
            "description": "Bad CAN frames by kind, counts.",
        },
        "frames": _int("CAN frames received, count."),
        "link_fault": {"type": "boolean", "description": "Whether the CAN link is a fault."},
        "position": _int("The emergency's device: its position in the line, 0-based."),
        "device": _str("The emergency's device: 'drive of joint N' or 'F/T sensor'."),
        "code": _int("The emergency's CiA 301 error code (0: the error is reset)."),
        "register": _int("The error register 0x1001 the emergency carried."),
        "data": {
            "type": "array",
            "items": {"type": "integer", "minimum": 0, "maximum": 255},
            "minItems": 5,
            "maxItems": 5,
            "description": "The emergency's five manufacturer bytes (crates/ecat-sim/DEVICES.md).",
        },
        "meaning": _str("The CiA 301 meaning of the emergency's code."),
    }
    return {
        "$schema": _DRAFT,
        "title": "iaac.Event",
        "description": "What the supervisor did or saw during the run.",
        **_obj(props, required=["kind", "at_ns"]),
    }


def _stop_schema() -> dict[str, Any]:
    stop = {
        "type": ["object", "null"],
        "description": "The engine's stop record (null: a run that ended without one).",
        "properties": {
            "kind": _str(
                "How it ended: completed, signal, duration, commanded, shutdown, "
                "or a fault's kind (iaac._core.STOP_KINDS), error."
            ),
            "reaction": {
                "type": ["string", "null"],
                "description": "The reaction: controlled, immediate (null: none).",
            },
            "at_ns": {
                "type": ["integer", "null"],
                "description": "When, ns of bus time (null: before the bus).",
            },
            "phase": {
                "type": ["integer", "null"],
                "description": "The task phase it interrupted (index).",
            },
            "message": _str("One line saying why."),
        },
        "required": ["kind", "message"],
        "additionalProperties": True,
    }
    summary = {
        "type": ["object", "null"],
        "additionalProperties": True,
        "description": "The run's summary as `iaac run --summary` writes it "
        "(iaac.run.summary: phases with force error mean/RMS/max in N, "
        "cycles, period and jitter in ns, duration_s in s, files, "
        "limits, telemetry, emergencies); null when the run could not be had.",
        "properties": {
            "phases": {
                "type": "array",
                "description": "Force error per task phase and force axis, N.",
            },
            "cycles": {
                "type": "object",
                "description": "Cycle counts; period and jitter percentiles, ns.",
            },
            "duration_s": {"type": ["number", "null"], "description": "Bus time, s."},
            "telemetry": {"type": "object", "description": "Samples written, unrecorded, live."},
            "stages": {
                "type": "object",
                "description": "The cycle's stage timing (iaac.run.stages): period_us, "
                "resolution_us, rows per stage then the work (stage, count, p50_us, p99_us, "
                "p999_us, max_us, mean_us, p999_of_period); absent when the engine's report "
                "was not at hand.",
            },
        },
    }
    return {
        "$schema": _DRAFT,
        "title": "iaac.Stop",
        "description": "How the run ended; the last message of a complete recording.",
        **_obj(
            {
                "stop": stop,
                "summary": summary,
                "exit_status": {
                    "type": ["integer", "null"],
                    "description": "The exit status of `iaac run` (null: not "
                    "decided by the writer's caller).",
                },
                "samples": _int("Samples written to the file, count."),
            }
        ),
    }


# ---- the configuration's schema, from the recorded configuration and the commented default ----


@cache
def _default_comments() -> dict[tuple[str, ...], str]:
    """``(table path…, key) → comment`` from the embedded default's end-of-line comments."""
    from iaac.run.config import DEFAULT_TOML

    out: dict[tuple[str, ...], str] = {}
    table: tuple[str, ...] = ()
    for line in DEFAULT_TOML.splitlines():
        m = re.match(r"^\s*\[\[?([A-Za-z0-9_.]+)\]\]?\s*(?:#\s*(.*))?$", line)
        if m:
            table = tuple(m.group(1).split("."))
            if m.group(2):
                out.setdefault(table, m.group(2).strip())
            continue
        m = re.match(r"^\s*([A-Za-z0-9_]+)\s*=.*?#\s*(.*)$", line)
        if m and not line.lstrip().startswith("#"):
            out.setdefault((*table, m.group(1)), m.group(2).strip())
    return out


#: What the default's comments leave to the section's header: the keys' units.
_CONFIG_UNITS: dict[str, str] = {
    "bus": "the EtherCAT bus",
    "bus.emulator": "the emulated arm (ecat-sim's tables)",
    "bus.emulator.drives": "the emulated drives",
    "cycle": "the control cycle",
    "controller": "the force law",
    "task": "the task",
    "task.phases": "the task's phases",
    "safety": "the cycle's safety bounds",
    "telemetry": "the recording",
    "api": "the control API",
    "bus.emulator.world.surface.direction": "horizontal direction of s (x, y; normalised)",
    "bus.emulator.sensor.counts_per_newton_metre": "resolution, counts per N·m",
    "bus.emulator.sensor.seed": "noise seed",
    "bus.emulator.faults.seed": "fault seed",
    "bus.emulator.faults.corrupt_rate": "probability a frame is corrupted (0 to 1)",
    "bus.emulator.faults.wkc_error_rate": "probability of a working-counter error (0 to 1)",
    "bus.emulator.faults.event": "scripted faults: kind, at (s), duration (s), device",
    "arm.base_to_shoulder": "base to shoulder centre, m",
    "arm.shoulder_to_elbow": "shoulder centre to elbow, m",
    "arm.elbow_to_wrist": "elbow to wrist centre, m",
    "arm.wrist_to_flange": "wrist centre to flange, m",
    "arm.lower_deg": "lower joint limits, deg",
    "arm.upper_deg": "upper joint limits, deg",
    "arm.joint_speed_limit_deg_s": "joint speed limits, deg/s",
    "force_sensor.faults": "scripted CAN faults: kind, at (s), count",
    "controller.b": "damping b per axis, N·s/m",
    "controller.k": "stiffness k per axis, N/m",
    "controller.ki": "integral gain ki per axis, 1/s",
    "controller.filter.kind": "the force filter: none, fir, first_order",
    "controller.filter.cutoff_hz": "cutoff frequency, Hz",
    "safety.sensor_range": "the F/T sensor's range per axis, N and N·m",
    "safety.max_wkc_errors": "working-counter errors in a row, then a controlled stop (count)",
    "safety.joint_limit_margin_deg": "margin inside the joint limits, deg",
    "safety.reference_angular_speed_deg_s": "bound on xr's angular speed, deg/s",
    "safety.reference_angular_acceleration_deg_s2": "bound on xr's angular acceleration, deg/s²",
}


def _config_node(
    value: Any, path: tuple[str, ...], comments: Mapping[tuple[str, ...], str]
) -> dict[str, Any]:
    key = tuple(p for p in path if not p.isdigit())
    name = ".".join(key)
    text = (
        comments.get(key)
        or _CONFIG_UNITS.get(name)
        or "see `iaac config --default` (SI units unless the name says _deg, _hz, _ns)"
    )
    desc = f"{name}: {text}" if name else text
    if isinstance(value, Mapping):
        props = {k: _config_node(v, (*path, k), comments) for k, v in value.items()}
        return _obj(props, description=desc)
    if isinstance(value, list):
        items = [_config_node(v, (*path, str(i)), comments) for i, v in enumerate(value)]
        out: dict[str, Any] = {"type": "array", "description": desc}
        if items:
            out["prefixItems"] = items
            out["items"] = False
        else:
            out["maxItems"] = 0
        return out
    if isinstance(value, bool):
        return {"type": "boolean", "description": desc}
    if isinstance(value, int):
        return {"type": "integer", "description": desc}
    if isinstance(value, float):
        return {"type": "number", "description": desc}
    if value in ("inf", "-inf"):
        return {"anyOf": [{"type": "number"}, {"enum": ["inf", "-inf"]}], "description": desc}
    if value is None:
        return {"type": "null", "description": desc}
    return {"type": "string", "description": desc}


def config_schema(config: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON Schema of ``/iaac/config`` for this configuration: every key it has, typed,
    described by the embedded default's comment for that key (units included)."""
    inner = _config_node(dict(config), (), _default_comments())
    body = _obj({"config": inner})
    inner["description"] = (
        "The run's configuration as `iaac run` validated it (the TOML keys "
        "of `iaac config --default`; units: SI — m, s, N, N·m, rad — "
        "unless a key's name says _deg, _hz, _ns)."
    )
    return {
        "$schema": _DRAFT,
        "title": "iaac.RunConfig",
        "description": "The run's configuration, recorded once, first.",
        **body,
    }


def json_schemas(config: Mapping[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """The JSON Schema of every JSON topic, by channel key (see ``iaac.run.telemetry.CHANNELS``)."""
    phase = {
        "$schema": _DRAFT,
        "title": "iaac.Phase",
        "description": "A task phase began.",
        **_obj(
            {
                "phase": _int("The phase's index in [[task.phases]] (the samples' phase field)."),
                "name": _str("Its kind: approach, hold, move."),
                "start_ns": _int("When it began, ns of bus time."),
            }
        ),
    }
    urdf = {
        "$schema": _DRAFT,
        "title": "std_msgs/String",
        "description": "The arm as a URDF (generated from [arm], `iaac urdf`), once, first: "
        "Foxglove's 3D panel loads it (URDF layer, source topic).",
        **_obj({"data": _str("The URDF XML; lengths in m, angles in rad.")}),
    }
    return {
        "config": config_schema(config or {}),
        "phase": phase,
        "event": _event_schema(),
        "stop": _stop_schema(),
        "robot_description": urdf,
        "tf": _frame_transforms(),
        "scene": _scene_update(),
        "surface": _scene_update(),
    }
