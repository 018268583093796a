"""The daemon's control cycle written in Python on numpy, the way a Python user would write it.

The honest baseline for the daemon's real-time cycle: the same work per cycle, with none of the
daemon's code — the process data decoded with ``struct``, the wrench turned into the base frame
through the forward kinematics, the FIR low-pass, the IAAC law (the PI stage, the saturation and
the admittance, the paper's eqs. (9)–(14) in the cascade form the daemon runs by default), the
reference, the analytic SRS inverse kinematics at the held arm angle, the safety checks and the
CSP targets encoded. Everything is vectorised over the six axes and the seven joints with
numpy, the setup (filter taps, gains, geometry) taken from the daemon's default configuration so
that both run the same law on the same arm.

``check_against_core`` proves at start-up that the law and the inverse kinematics here are the
daemon's (``iaac._core.IntegralAdmittance``, ``iaac._core.SrsArm``), so the baseline does the
same work, not less.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass

import numpy as np
import scipy.signal

from iaac import _core

# CiA 402: statusword "operation enabled" under its mask, the fault bit; controlword "enable
# operation"; the CSP mode.
STATUS_MASK, STATUS_ENABLED, STATUS_FAULT = 0x006F, 0x0027, 0x0008
CONTROL_ENABLE_OPERATION = 0x000F
CSP = 8
DRIVE_OUT = struct.Struct("<Hib")


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _zyz(r: np.ndarray, elbow_up: bool) -> tuple[float, float, float]:
    """(a, b, c) with r = Rz(a) Ry(b) Rz(c), b of the sign asked for."""
    sb = math.hypot(r[0, 2], r[1, 2]) * (1.0 if elbow_up else -1.0)
    b = math.atan2(sb, r[2, 2])
    if abs(sb) < 1e-12:
        return math.atan2(r[1, 0], r[0, 0]), b, 0.0
    return math.atan2(r[1, 2] / sb, r[0, 2] / sb), b, math.atan2(r[2, 1] / sb, -r[2, 0] / sb)


def _rodrigues(u: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


@dataclass
class Arm:
    """The 7-DOF SRS arm: joints z y z y z y z, link lengths and the tool along the flange z."""

    d_bs: float
    d_se: float
    d_ew: float
    d_wf: float
    tool: float
    lower: np.ndarray
    upper: np.ndarray

    def chain(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """R03, the wrist centre, the flange rotation R07 and the TCP position."""
        r03 = _rz(q[0]) @ _ry(q[1]) @ _rz(q[2])
        shoulder = np.array([0.0, 0.0, self.d_bs])
        r04 = r03 @ _ry(q[3])
        elbow = shoulder + r03[:, 2] * self.d_se
        wrist = elbow + r04[:, 2] * self.d_ew
        r07 = r04 @ _rz(q[4]) @ _ry(q[5]) @ _rz(q[6])
        return r03, wrist, r07, wrist + r07[:, 2] * (self.d_wf + self.tool)

    def reference(self, x_sw: np.ndarray, q4: float) -> np.ndarray:
        """R03° (q3 = 0) putting the wrist centre at ``x_sw`` from the shoulder."""
        vx, vz = self.d_ew * math.sin(q4), self.d_se + self.d_ew * math.cos(q4)
        q1 = math.atan2(x_sw[1], x_sw[0])
        q2 = math.atan2(math.hypot(x_sw[0], x_sw[1]), x_sw[2]) - math.atan2(vx, vz)
        return _rz(q1) @ _ry(q2)

    def arm_angle(self, q: np.ndarray) -> float:
        r03, wrist, _, _ = self.chain(q)
        x_sw = wrist - np.array([0.0, 0.0, self.d_bs])
        u = x_sw / np.linalg.norm(x_sw)
        rot = r03 @ self.reference(x_sw, q[3]).T
        w = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
        return math.atan2(0.5 * float(u @ w), 0.5 * (np.trace(rot) - 1.0))

    def inverse(self, r07: np.ndarray, p: np.ndarray, psi: float, near: np.ndarray) -> np.ndarray:
        """The joints placing the TCP at ``p`` with flange rotation ``r07`` at arm angle
        ``psi``, on the branch (elbow, shoulder and wrist signs) of ``near``."""
        wrist = p - r07[:, 2] * (self.d_wf + self.tool)
        x_sw = wrist - np.array([0.0, 0.0, self.d_bs])
        length = float(np.linalg.norm(x_sw))
        c4 = (length**2 - self.d_se**2 - self.d_ew**2) / (2.0 * self.d_se * self.d_ew)
        if abs(c4) > 1.0:
            raise ValueError(f"target out of reach: {length:.4f} m from the shoulder")
        q4 = math.copysign(math.acos(c4), near[3])
        r03 = _rodrigues(x_sw / length, psi) @ self.reference(x_sw, q4)
        q1, q2, q3 = _zyz(r03, near[1] >= 0.0)
        r47 = (r03 @ _ry(q4)).T @ r07
        q5, q6, q7 = _zyz(r47, near[5] >= 0.0)
        q = np.array([q1, q2, q3, q4, q5, q6, q7])
        # The representative of each angle nearest the joints it continues from.
        return q + 2.0 * math.pi * np.round((near - q) / (2.0 * math.pi))


class Cascade:
    """The IAAC law on six axes: u = sat(ef + ki ∫ef) with the integral by the trapezoid
    (eqs. (10), (11)), then ex = u / (m s² + b s + k) by Tustin; unsaturated, the two together
    are eqs. (13)/(14)."""

    def __init__(self, m, b, k, ki, u_max, dt: float) -> None:
        m, b, k, ki = (np.asarray(v, float) for v in (m, b, k, ki))
        self.u_max = np.asarray(u_max, float)
        self.dt, self.ki = dt, ki
        a0 = 4.0 * m + 2.0 * b * dt + k * dt * dt
        self.a1 = (2.0 * k * dt * dt - 8.0 * m) / a0
        self.a2 = (4.0 * m - 2.0 * b * dt + k * dt * dt) / a0
        self.g = dt * dt / a0
        self.z = np.zeros(6)
        self.half1 = np.zeros(6)
        self.u1 = np.zeros(6)
        self.u2 = np.zeros(6)
        self.x1 = np.zeros(6)
        self.x2 = np.zeros(6)

    def step(self, ef: np.ndarray) -> np.ndarray:
        half = 0.5 * self.dt * self.ki * ef
        z_try = self.z + half + self.half1
        self.half1 = half
        u_try = ef + z_try
        bound = self.u_max
        # Anti-windup by conditional integration: a step that would drive u past the bound
        # integrates only up to it, and the integral never holds more than the bound passes.
        z = np.where(
            (u_try > bound) & (z_try > self.z),
            np.maximum(self.z, bound - ef),
            np.where((u_try < -bound) & (z_try < self.z), np.minimum(self.z, -bound - ef), z_try),
        )
        self.z = np.clip(z, -bound, bound)
        u = np.clip(ef + self.z, -bound, bound)
        x = self.g * (u + 2.0 * self.u1 + self.u2) - self.a1 * self.x1 - self.a2 * self.x2
        self.u2, self.u1, self.x2, self.x1 = self.u1, u, self.x1, x
        return x


class PythonCycle:
    """One control cycle from the bus inputs to the drives' outputs."""

    def __init__(self, rate_hz: float, counts_per_rad: float, force_axis: int = 2) -> None:
        cfg = json.loads(_core.RunConfig.default().to_json())
        arm, ctl, safety = cfg["arm"], cfg["controller"], cfg["safety"]
        self.dt = 1.0 / rate_hz
        self.cpr = counts_per_rad
        self.arm = Arm(
            arm["base_to_shoulder"],
            arm["shoulder_to_elbow"],
            arm["elbow_to_wrist"],
            arm["wrist_to_flange"],
            arm["tool"],
            np.radians(arm["lower_deg"]),
            np.radians(arm["upper_deg"]),
        )
        margin = math.radians(safety["joint_limit_margin_deg"])
        self.q_lo, self.q_hi = self.arm.lower + margin, self.arm.upper - margin
        self.q_step = np.radians(arm["joint_speed_limit_deg_s"]) * self.dt
        self.force_limit = np.asarray(safety["force_limit"], float)
        self.sensor_range = np.asarray(safety["sensor_range"], float)
        f = ctl["filter"]
        self.taps = scipy.signal.firwin(
            f["taps"], f["cutoff_hz"], window=f["window"], fs=rate_hz
        ).astype(float)
        self.history = np.zeros((len(self.taps), 6))
        self.head = 0
        # A hold of 0 N in free space with a spring (as the daemon's benchmark run).
        self.law = Cascade(ctl["m"], ctl["b"], [1000.0] * 6, [0.0] * 6, ctl["u_max"], self.dt)
        self.enabled = np.zeros(6, bool)
        self.enabled[force_axis] = True
        self.fd = np.zeros(6)
        self.counts_per_n = 1000.0
        self.bias = np.zeros(6)
        self.hold: tuple[np.ndarray, np.ndarray, float] | None = None
        self.q_cmd = np.zeros(7)
        self.faults = 0

    def start(self, positions: list[int]) -> None:
        """Hold the pose the joints are in."""
        q = np.asarray(positions, float) / self.cpr
        _, _, r07, p = self.arm.chain(q)
        self.hold = (r07, p, self.arm.arm_angle(q))
        self.q_cmd = q

    def step(self, drive_inputs: list[bytes], sensor_input: bytes, wkc_ok: bool) -> list[bytes]:
        assert self.hold is not None
        # Read the inputs.
        status = np.empty(7, np.int64)
        counts = np.empty(7)
        for j, raw in enumerate(drive_inputs):
            status[j], counts[j] = struct.unpack_from("<Hi", raw, 0)
        q = counts / self.cpr
        raw = np.frombuffer(sensor_input, "<i4", 6) / self.counts_per_n - self.bias
        # The wrench in the base frame, through the flange rotation of the measured joints.
        _, _, r07, _ = self.arm.chain(q)
        wrench = np.concatenate((r07 @ raw[:3], r07 @ raw[3:]))
        # FIR low-pass over the newest len(taps) samples.
        self.history[self.head] = wrench
        self.head = (self.head + 1) % len(self.taps)
        order = np.roll(np.arange(len(self.taps))[::-1], self.head)
        filtered = self.taps @ self.history[order]
        # The law on the enabled axes; the reference xr = xd + ex.
        ex = np.where(self.enabled, self.law.step(np.where(self.enabled, filtered - self.fd, 0)), 0)
        r_hold, p_hold, psi = self.hold
        r_cmd = _rodrigues_vector(ex[3:]) @ r_hold
        q_cmd = self.arm.inverse(r_cmd, p_hold + ex[:3], psi, self.q_cmd)
        # Safety: the bus, the drives' state, joint limits and speed, force limit and range.
        fault = not wkc_ok
        fault |= bool(np.any(status & STATUS_FAULT))
        fault |= bool(np.any((status & STATUS_MASK) != STATUS_ENABLED))
        fault |= bool(np.any((q_cmd < self.q_lo) | (q_cmd > self.q_hi)))
        fault |= bool(np.any(np.abs(q_cmd - self.q_cmd) > self.q_step))
        fault |= bool(np.any(np.abs(filtered) > self.force_limit))
        fault |= bool(np.any(np.abs(raw) > self.sensor_range))
        if fault:
            self.faults += 1
        else:
            self.q_cmd = q_cmd
        # The CSP targets.
        targets = np.rint(self.q_cmd * self.cpr).astype(np.int64)
        return [DRIVE_OUT.pack(CONTROL_ENABLE_OPERATION, int(t), CSP) for t in targets]


def _rodrigues_vector(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    if angle < 1e-15:
        return np.eye(3)
    return _rodrigues(v / angle, angle)


def check_against_core(samples: int = 200, seed: int = 7) -> tuple[float, float]:
    """The largest differences between this law and the daemon's (m, over saturating and
    unsaturated force errors) and between this inverse kinematics and the daemon's (rad, at
    random poses near the paper's experiment pose); raises when either exceeds 1e-9."""
    rng = np.random.default_rng(seed)
    law_diff = max(_law_difference(rng, scale) for scale in (2.0, 200.0))
    ik_diff = _ik_difference(rng, samples)
    if law_diff > 1e-9 or ik_diff > 1e-9:
        raise AssertionError(
            f"the Python cycle differs from the daemon's: law {law_diff:.3g} m, "
            f"inverse kinematics {ik_diff:.3g} rad"
        )
    return law_diff, ik_diff


def _law_difference(rng: np.random.Generator, scale: float) -> float:
    dt, m, b, k, ki, u_max = 1e-3, 1.0, 300.0, 1000.0, 5.0, 50.0
    core = _core.IntegralAdmittance(m=m, b=b, k=k, ki=ki, dt=dt, u_max=u_max)
    ours = Cascade([m] * 6, [b] * 6, [k] * 6, [ki] * 6, [u_max] * 6, dt)
    worst = 0.0
    for _ in range(2000):
        ef = rng.normal(0.0, scale, 6)
        worst = max(worst, float(np.max(np.abs(np.asarray(core.step(ef)) - ours.step(ef)))))
    return worst


def _ik_difference(rng: np.random.Generator, samples: int) -> float:
    cfg = json.loads(_core.RunConfig.default().to_json())["arm"]
    ours = PythonCycle(1000.0, 1.0).arm
    tool = np.eye(4)
    tool[2, 3] = cfg["tool"]
    core = _core.SrsArm(
        base_to_shoulder=cfg["base_to_shoulder"],
        shoulder_to_elbow=cfg["shoulder_to_elbow"],
        elbow_to_wrist=cfg["elbow_to_wrist"],
        wrist_to_flange=cfg["wrist_to_flange"],
        tool=tool,
    )
    base = np.radians([0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0])
    worst = 0.0
    for _ in range(samples):
        q = base + rng.uniform(-0.3, 0.3, 7)
        _, _, r07, p = ours.chain(q)
        near = q + rng.uniform(-0.01, 0.01, 7)
        psi = ours.arm_angle(q)
        mine = ours.inverse(r07, p, psi, near)
        theirs = np.asarray(core.inverse_with_arm_angle(np.asarray(core.forward(q)), psi, near))
        worst = max(
            worst,
            abs(psi - core.arm_angle(q)),
            float(np.max(np.abs(mine - theirs))),
            float(np.max(np.abs(mine - q))),
        )
    return worst
