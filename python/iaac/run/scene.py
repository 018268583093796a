"""The arm and its surroundings for Foxglove's 3D panel: the URDF of the configured SRS arm,
its link frames from the measured joints, the measured and desired force, and the surface.

Frames (the URDF's links): ``base_link`` (the arm's base frame = the task frame, z up) →
``link1`` … ``link7`` (after joints 1 … 7, axes z, y, z, y, z, y, z) → ``flange`` → ``tool``
(the probe's tip, the TCP). Joints 1–3 turn at the shoulder centre (``base_to_shoulder`` above
the base), joint 4 at the elbow (``shoulder_to_elbow`` along link3's z), joints 5–7 at the wrist
centre (``elbow_to_wrist`` along link4's z); the flange is ``wrist_to_flange`` along link7's z
and the tip ``tool`` further. This is ``iaac.SrsArm``'s chain (crates/iaac-core/src/kinematics/
forward.rs), so the URDF's forward kinematics is the engine's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FORCE_SCALE",
    "JOINT_AXES",
    "LINKS",
    "frame_transforms",
    "link_poses",
    "surface_height",
    "surface_update",
    "tool_tips",
    "urdf",
    "wrench_update",
]

#: The links, base to tip.
LINKS: tuple[str, ...] = (
    "base_link",
    "link1",
    "link2",
    "link3",
    "link4",
    "link5",
    "link6",
    "link7",
    "flange",
    "tool",
)
#: Each revolute joint's axis (joints 1 … 7).
JOINT_AXES: tuple[str, ...] = ("z", "y", "z", "y", "z", "y", "z")
#: Arrow length per newton, m/N (5 N: 5 cm).
FORCE_SCALE = 0.01

_PAPER = {
    "base_to_shoulder": 0.20,
    "shoulder_to_elbow": 0.33,
    "elbow_to_wrist": 0.33,
    "wrist_to_flange": 0.14,
    "tool": 0.05,
}


def _arm(arm: Mapping[str, Any]) -> dict[str, Any]:
    return {
        **_PAPER,
        "lower_deg": [-180.0] * 7,
        "upper_deg": [180.0] * 7,
        "joint_speed_limit_deg_s": [90.0] * 7,
        **dict(arm),
    }


def _origins(arm: Mapping[str, Any]) -> list[tuple[float, float, float]]:
    """The origin of each joint (1 … 7, then flange and tool) in its parent link, m."""
    a = _arm(arm)
    z = [
        a["base_to_shoulder"],
        0.0,
        0.0,
        a["shoulder_to_elbow"],
        a["elbow_to_wrist"],
        0.0,
        0.0,
        a["wrist_to_flange"],
        a["tool"],
    ]
    return [(0.0, 0.0, float(v)) for v in z]


def urdf(arm: Mapping[str, Any], name: str = "iaac_srs_arm") -> str:
    """The URDF of the SRS arm of an ``[arm]`` table (lengths in m, limits in deg and deg/s as
    the configuration gives them; the URDF has rad and rad/s). Visuals are plain cylinders and
    spheres along the links."""
    from xml.sax.saxutils import quoteattr  # imports urllib: only when a URDF is made

    a = _arm(arm)
    org = _origins(a)
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- The SRS arm of iaac's [arm] (base_to_shoulder {a['base_to_shoulder']:g}, "
        f"shoulder_to_elbow {a['shoulder_to_elbow']:g}, elbow_to_wrist "
        f"{a['elbow_to_wrist']:g}, wrist_to_flange {a['wrist_to_flange']:g}, tool "
        f"{a['tool']:g} m): `iaac urdf`. -->",
        f"<robot name={quoteattr(name)}>",
        '  <material name="arm"><color rgba="0.75 0.75 0.78 1"/></material>',
        '  <material name="joint"><color rgba="0.25 0.35 0.55 1"/></material>',
        '  <material name="probe"><color rgba="0.85 0.45 0.1 1"/></material>',
    ]

    def cylinder(length: float, radius: float, material: str = "arm") -> str:
        if length <= 0.0:
            return ""
        return (
            f'    <visual><origin xyz="0 0 {length / 2!r}" rpy="0 0 0"/><geometry>'
            f'<cylinder radius="{radius!r}" length="{length!r}"/></geometry>'
            f'<material name="{material}"/></visual>'
        )

    def sphere(radius: float) -> str:
        return (
            f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius='
            f'"{radius!r}"/></geometry><material name="joint"/></visual>'
        )

    visuals = {
        "base_link": cylinder(a["base_to_shoulder"], 0.06),
        "link1": sphere(0.055),
        "link3": cylinder(a["shoulder_to_elbow"], 0.04),
        "link4": sphere(0.045) + cylinder(a["elbow_to_wrist"], 0.035),
        "link5": sphere(0.04),
        "link7": cylinder(a["wrist_to_flange"], 0.03),
        "flange": cylinder(a["tool"], 0.005, "probe"),
    }
    for link in LINKS:
        body = visuals.get(link, "")
        lines.append(f'  <link name="{link}">' + (f"\n{body}\n  </link>" if body else "</link>"))
    for j in range(7):
        x, y, z = org[j]
        axis = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}[JOINT_AXES[j]]
        lo, hi = math.radians(a["lower_deg"][j]), math.radians(a["upper_deg"][j])
        vel = math.radians(a["joint_speed_limit_deg_s"][j])
        lines += [
            f'  <joint name="joint{j + 1}" type="revolute">',
            f'    <parent link="{LINKS[j]}"/><child link="{LINKS[j + 1]}"/>',
            f'    <origin xyz="{x!r} {y!r} {z!r}" rpy="0 0 0"/><axis xyz="{axis}"/>',
            f'    <limit lower="{lo!r}" upper="{hi!r}" velocity="{vel!r}" effort="0"/>',
            "  </joint>",
        ]
    for j, (parent, child) in enumerate((("link7", "flange"), ("flange", "tool")), start=7):
        x, y, z = org[j]
        lines += [
            f'  <joint name="{child}_joint" type="fixed">',
            f'    <parent link="{parent}"/><child link="{child}"/>',
            f'    <origin xyz="{x!r} {y!r} {z!r}" rpy="0 0 0"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _joint_quaternions(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N, 7, 4) quaternions (x, y, z, w) of the joint rotations."""
    half = np.asarray(q, dtype=np.float64) * 0.5
    out = np.zeros((*half.shape, 4))
    s, c = np.sin(half), np.cos(half)
    for j, ax in enumerate(JOINT_AXES):
        out[..., j, "xyz".index(ax)] = s[..., j]
    out[..., 3] = c
    return out


def _rot(axis: str, angle: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((*angle.shape, 3, 3))
    if axis == "z":
        r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    else:
        r[..., 0, 0], r[..., 0, 2], r[..., 2, 0], r[..., 2, 2], r[..., 1, 1] = c, s, -s, c, 1.0
    return r


def link_poses(
    arm: Mapping[str, Any], q: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Every link's pose in the base frame for joints ``q`` ((N, 7) rad): rotations
    (N, 10, 3, 3) and positions (N, 10, 3) m, in :data:`LINKS` order (the tool last)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    org = np.asarray(_origins(arm))
    rot = np.zeros((n, len(LINKS), 3, 3))
    pos = np.zeros((n, len(LINKS), 3))
    r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    p = np.zeros((n, 3))
    rot[:, 0], pos[:, 0] = r, p
    for k in range(1, len(LINKS)):
        p = p + np.einsum("nij,j->ni", r, org[k - 1])
        if k <= 7:
            r = r @ _rot(JOINT_AXES[k - 1], q[:, k - 1])
        rot[:, k], pos[:, k] = r, p
    return rot, pos


def tool_tips(arm: Mapping[str, Any], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """The tool tip's position (N, 3), m, for joints ``q`` ((N, 7) rad): ``iaac.SrsArm``'s
    forward kinematics (the engine's), one call per row."""
    from iaac import SrsArm

    a = _arm(arm)
    tool = np.eye(4)
    tool[2, 3] = a["tool"]
    model = SrsArm(
        a["base_to_shoulder"],
        a["shoulder_to_elbow"],
        a["elbow_to_wrist"],
        a["wrist_to_flange"],
        tool=tool,
    )
    rows = np.atleast_2d(np.asarray(q, dtype=np.float64))
    return np.array([model.forward(r)[:3, 3] for r in rows]).reshape(-1, 3)


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _r(x: float, digits: int) -> float:
    v = round(float(x), digits)
    return 0.0 if v == 0.0 else v


def frame_transforms(
    arm: Mapping[str, Any], q: NDArray[np.float64], log_times: Sequence[int]
) -> list[dict[str, Any]]:
    """A ``foxglove.FrameTransforms`` message per row of ``q`` ((N, 7) rad) at Unix times
    ``log_times`` (ns): one transform per URDF joint, parent → child (the quaternions rounded
    to 1e-9: the tip moves less than 2e-8 m for it)."""
    quat = _joint_quaternions(np.atleast_2d(q))
    org = _origins(arm)
    out = []
    for i, t in enumerate(log_times):
        stamp = _time(int(t))
        tfs = []
        for k in range(9):
            x, y, z = org[k]
            if k < 7:
                qx, qy, qz, qw = (_r(v, 9) for v in quat[i, k])
            else:
                qx, qy, qz, qw = 0.0, 0.0, 0.0, 1.0
            tfs.append(
                {
                    "timestamp": stamp,
                    "parent_frame_id": LINKS[k],
                    "child_frame_id": LINKS[k + 1],
                    "translation": {"x": x, "y": y, "z": z},
                    "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                }
            )
        out.append({"transforms": tfs})
    return out


def _arrow_quaternion(v: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """The rotation taking +x onto the direction of ``v`` (identity for a zero vector)."""
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return (0.0, 0.0, 0.0, 1.0)
    u = v / n
    w = 1.0 + u[0]
    if w < 1e-9:  # opposite to +x: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    x, y, z = 0.0, -u[2], u[1]
    m = math.sqrt(w * w + y * y + z * z)
    return (x, y / m, z / m, w / m)


_EMPTY: dict[str, list[Any]] = {
    "cubes": [],
    "spheres": [],
    "cylinders": [],
    "texts": [],
    "models": [],
}
_DURATION0 = {"sec": 0, "nsec": 0}
_ORIGIN = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _arrow(
    tail: NDArray[np.float64], force: NDArray[np.float64], color: dict[str, float]
) -> dict[str, Any]:
    qx, qy, qz, qw = _arrow_quaternion(force)
    length = float(np.linalg.norm(force)) * FORCE_SCALE
    head = min(0.012, length * 0.4)
    # A drawing: 10 µm and 1e-5 of a turn are below what it shows.
    return {
        "pose": {
            "position": {k: _r(v, 5) for k, v in zip("xyz", tail, strict=True)},
            "orientation": {"x": _r(qx, 5), "y": _r(qy, 5), "z": _r(qz, 5), "w": _r(qw, 5)},
        },
        "shaft_length": _r(max(length - head, 0.0), 5),
        "shaft_diameter": 0.004,
        "head_length": _r(head, 5),
        "head_diameter": 0.01,
        "color": color,
    }


def wrench_update(
    arm: Mapping[str, Any], samples: NDArray[np.void], log_times: Sequence[int]
) -> list[dict[str, Any]]:
    """A ``foxglove.SceneUpdate`` per sample: the measured force f (blue) and the desired fd
    (orange) as arrows at the tool tip, task frame (``base_link``), :data:`FORCE_SCALE` m/N."""
    tips = tool_tips(arm, samples["q"])
    out = []
    for i, t in enumerate(log_times):
        tip = tips[i]
        f = np.asarray(samples["wrench_filtered"][i, :3], dtype=np.float64)
        fd = np.asarray(samples["fd"][i, :3], dtype=np.float64)
        f = np.where(np.isfinite(f), f, 0.0)
        entity = {
            "timestamp": _time(int(t)),
            "frame_id": "base_link",
            "id": "wrench",
            "lifetime": _DURATION0,
            "frame_locked": False,
            "metadata": [
                {
                    "key": "arrows",
                    "value": "f measured (blue), fd desired (orange), at the tool tip",
                },
                {"key": "scale_m_per_N", "value": f"{FORCE_SCALE:g}"},
            ],
            "arrows": [
                _arrow(tip, f, _color(0.12, 0.47, 0.71)),
                _arrow(tip, fd, _color(1.0, 0.5, 0.05, 0.8)),
            ],
            "lines": [],
            "triangles": [],
            **_EMPTY,
        }
        out.append({"deletions": [], "entities": [entity]})
    return out


# ---- the surface -------------------------------------------------------------------------


def _initial_tip(config: Mapping[str, Any]) -> NDArray[np.float64]:
    """The probe tip at the emulated world's initial pose (the emulator's arm: the paper's
    geometry with the configured probe, crates/iaac-daemon/src/emulated.rs)."""
    world = config["bus"]["emulator"]["world"]
    q0 = np.radians(np.asarray(world["initial_deg"], dtype=np.float64))
    tool = config.get("arm", {}).get("tool", _PAPER["tool"])
    _, pos = link_poses({**_PAPER, "tool": tool}, q0[None, :])
    tip: NDArray[np.float64] = pos[0, -1]
    return tip


def surface_height(
    config: Mapping[str, Any] | None,
) -> Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]] | None:
    """The surface's height z(x, y) (m, base frame) where the run knows it — the emulated
    world's ``[bus.emulator.world.surface]`` — else None (a real arm's surface is unknown)."""
    try:
        if config is None or config["bus"]["interface"] != "emulated":
            return None
        surf = config["bus"]["emulator"]["world"]["surface"]
        tip = _initial_tip(config)
    except (KeyError, TypeError):
        return None
    kind = surf.get("kind")
    if kind == "plane":
        sx, sy = float(surf.get("slope_x", 0.0)), float(surf.get("slope_y", 0.0))
        z0 = tip[2] + float(surf.get("height", -0.001)) - sx * tip[0] - sy * tip[1]
        return lambda x, y: z0 + sx * np.asarray(x) + sy * np.asarray(y)
    origin = surf.get("origin") or [tip[0], tip[1]]
    d = np.asarray(surf.get("direction", [1.0, 0.0]), dtype=np.float64)
    d = d / np.linalg.norm(d)

    def along(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (np.asarray(x) - origin[0]) * d[0] + (
            np.asarray(y) - origin[1]
        ) * d[1]
        return out

    if kind == "ridge":
        h, amp, wl = float(surf["height"]), float(surf["amplitude"]), float(surf["wavelength"])
        return lambda x, y: tip[2] + h + amp * np.sin(2.0 * math.pi * along(x, y) / wl)
    if kind == "profile":
        from iaac import Profile

        spec = surf["profile"]
        prof = (
            Profile.constant(float(spec))
            if isinstance(spec, (int, float))
            else Profile.from_spec(json.dumps(spec))
        )
        evaluate = np.vectorize(prof.eval, otypes=[np.float64])
        return lambda x, y: tip[2] + evaluate(along(x, y))
    return None


def surface_update(
    config: Mapping[str, Any] | None,
    log_time: int,
    half_size: tuple[float, float] = (0.15, 0.05),
    steps: tuple[int, int] = (60, 5),
) -> dict[str, Any] | None:
    """A ``foxglove.SceneUpdate`` with the known surface as triangles over a patch around the
    probe's start (``half_size`` m in x and y), None when the surface is not known."""
    height = surface_height(config)
    if height is None or config is None:
        return None
    tip = _initial_tip(config)
    xs = np.linspace(tip[0] - half_size[0], tip[0] + half_size[0], steps[0] + 1)
    ys = np.linspace(tip[1] - half_size[1], tip[1] + half_size[1], steps[1] + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gz = height(gx, gy)

    def p(i: int, j: int) -> dict[str, float]:
        return {"x": _r(gx[i, j], 6), "y": _r(gy[i, j], 6), "z": _r(gz[i, j], 6)}

    points = []
    for i in range(steps[0]):
        for j in range(steps[1]):
            points += [p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j), p(i + 1, j + 1), p(i, j + 1)]
    profile = [p(i, steps[1] // 2) for i in range(steps[0] + 1)]
    entity = {
        "timestamp": _time(int(log_time)),
        "frame_id": "base_link",
        "id": "surface",
        "lifetime": _DURATION0,
        "frame_locked": False,
        "metadata": [
            {
                "key": "surface",
                "value": str(config["bus"]["emulator"]["world"]["surface"].get("kind")),
            }
        ],
        "arrows": [],
        "lines": [
            {
                "type": 0,
                "pose": _ORIGIN,
                "thickness": 0.002,
                "scale_invariant": False,
                "points": profile,
                "color": _color(0.2, 0.2, 0.2),
                "colors": [],
                "indices": [],
            }
        ],
        "triangles": [
            {
                "pose": _ORIGIN,
                "points": points,
                "color": _color(0.55, 0.7, 0.55, 0.6),
                "colors": [],
                "indices": [],
            }
        ],
        **_EMPTY,
    }
    return {"deletions": [], "entities": [entity]}
