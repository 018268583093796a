"""The validated TOML configuration (:mod:`iaac.config`) as the engine's ``RunConfig`` JSON
(crates/iaac-daemon/src/lib.rs documents that schema).

:func:`to_run_config` is the one translation; :func:`to_run_config_json` serializes it for
``iaac._core.Engine``. Everything the TOML asks for that the engine cannot do is refused here,
before anything starts, with a :class:`iaac.config.ConfigError` naming the TOML key.

The mapping, TOML key → RunConfig key:

- ``cycle.rate_hz`` → ``rate_hz``; ``cycle.clock`` → ``clock``; ``cycle.duration`` (> 0) →
  ``max_cycles = ceil(duration × rate)`` (the engine shuts down cleanly at the bound, so a
  virtual-clock run stops at the same bus time as a real-time one; the supervisor also sends a
  stop at that time), 0 → ``max_cycles = null`` (the run ends with the task).
- ``cycle.fifo_priority`` (0 → ``null``), ``cycle.cpus`` (empty → ``null``),
  ``cycle.lock_memory``, ``cycle.timer_slack_ns`` (0 → ``null``) → ``rt.*``.
- ``bus.interface`` → ``bus``: ``"emulated"`` or ``{"interface": name}``; ``bus.pdu_timeout``
  (s, > 0) → ``pdu_timeout_ms``, 0 → absent (the engine's ¾ period).
- ``bus.world`` → ``emulator``: ``ke`` → ``ke``, ``noise`` → ``force_noise`` (torques
  noiseless: ``torque_noise = 0``), ``seed`` → ``seed``, ``encoder_counts_per_rev`` → the
  same; the surface ``h(x) = −gap + amplitude
  sin(2π x / wavelength)`` → ``surface = {"kind": "profile", "profile": sinusoid(offset −gap,
  amplitude, frequency 1/wavelength), "direction": [1, 0]}`` (the engine's ``curved`` surface is a
  cosine, so the sine is given as a profile: the same function), or ``flat {gap}`` when the
  amplitude is 0.
- ``arm.*`` → ``arm.*`` (same keys).
- ``sensor.rotation``, ``sign``, ``bias``, ``tare_samples`` → ``sensor.*``; ``sensor.scale``
  must be 1 on every channel (the engine has no scale: refused otherwise).
- ``force_sensor.source``: ``"ethercat"`` → ``force_source = {"kind": "ethercat"}``; ``"can"``
  → ``{"kind": "external", "max_age_s": force_sensor.max_age}`` (the supervisor's CAN reader
  publishes the samples, :mod:`iaac.can`); the other ``force_sensor`` keys are the supervisor's.
- ``controller.law``, ``realization``, ``m``, ``b``, ``k``, ``ki`` → the same keys (``ki`` sent
  as 0 with ``law = "classical"``, which has no integral); ``controller.axes`` (indices) → axis
  names; ``controller.u_max`` (per axis) → one ``u_max``: the controlled axes must agree (refused
  otherwise), ``inf`` → ``null``; ``controller.filter`` → ``controller.filter``
  (``none`` | ``first_order {cutoff_hz}`` | ``fir {cutoff_hz, taps, window}``).
  ``controller.ke`` and ``allow_unstable`` belong to the Python stability check only.
- ``force_axis``: the first translational axis of ``controller.axes`` (refused when there is
  none: the engine's task needs one).
- ``task.phases`` → ``task``: approach {direction, speed, contact_force, timeout}; hold {fd,
  duration}; move {line = end − start, duration = length / speed, fd}. Profiles: a constant as a
  number, ``sinusoid.phase`` → ``phase_rad``, piecewise ``{start, profile}`` as it is.
- ``safety.force_limit``, ``sensor_range``, ``max_lost_frames``, ``max_wkc_errors``,
  ``joint_limit_margin_deg``, ``stuck_samples``, ``sensor_counter_timeout`` (0 → null),
  ``reference_speed``, ``reference_acceleration``, ``reference_angular_speed_deg_s``,
  ``reference_angular_acceleration_deg_s2``, ``force_ramp_time``, ``retract_distance``,
  ``retract_speed`` → ``safety.*``; ``safety.watchdog_timeout`` → ``safety.watchdog_timeout`` on
  the real-time clock and ``null`` on the virtual clock (there the engine's watchdog counts
  virtual time, which runs many times faster than the supervisor's wall-clock heartbeats).
- ``autostart = true``. ``telemetry_capacity``: 2^15 samples on the real-time clock; on the
  virtual clock, room for the whole run (the engine may run far ahead of the supervisor's
  drains), at most 2^22.
- ``telemetry.*`` and ``api.*`` are the supervisor's, not the engine's.
"""

from __future__ import annotations

import json
import math
from typing import Any

from iaac import config as cfg

__all__ = ["MAX_TELEMETRY_CAPACITY", "check_with_engine", "to_run_config", "to_run_config_json"]

#: The engine's largest telemetry ring, samples.
MAX_TELEMETRY_CAPACITY = 1 << 22
_REALTIME_CAPACITY = 1 << 15


def _profile(p: cfg.ProfileSpec) -> Any:
    if p.kind == "constant":
        return dict(p.params)["value"]
    if p.kind == "piecewise":
        return {"kind": "piecewise",
                "pieces": [{"start": s, "profile": _profile(spec)} for s, spec in p.pieces]}
    params = dict(p.params)
    if p.kind == "sinusoid":
        params["phase_rad"] = params.pop("phase", 0.0)
    return {"kind": p.kind, **params}


def _phase(p: cfg.Phase) -> dict[str, Any]:
    if isinstance(p, cfg.ApproachPhase):
        return {"kind": "approach", "direction": list(p.direction), "speed": p.speed,
                "contact_force": p.contact_force, "timeout": p.timeout}
    if isinstance(p, cfg.HoldPhase):
        return {"kind": "hold", "fd": _profile(p.fd), "duration": p.duration}
    return {"kind": "move", "line": list(p.displacement), "duration": p.duration,
            "fd": _profile(p.fd)}


def _surface(w: cfg.EmulatedWorld) -> dict[str, Any]:
    if w.amplitude == 0.0:
        return {"kind": "flat", "gap": w.gap}
    return {"kind": "profile", "direction": [1.0, 0.0],
            "profile": {"kind": "sinusoid", "offset": -w.gap, "amplitude": w.amplitude,
                        "frequency_hz": 1.0 / w.wavelength, "phase_rad": 0.0}}


def _run_seconds(c: cfg.Config) -> float:
    """An upper bound of the run's bus time, s: the task (or the duration), the stop, margins."""
    if c.cycle.duration > 0.0:
        task = c.cycle.duration
    else:
        task = 0.0
        for p in c.task.phases:
            task += p.timeout if isinstance(p, cfg.ApproachPhase) else p.duration
    s = c.safety
    stop = s.force_ramp_time + s.retract_distance / s.retract_speed
    # Bring-up, enabling (at most the engine's 2 s enable time-out) and the tare before the task.
    return task + stop + 2.0 + c.sensor.tare_samples / c.cycle.rate_hz + 2.0


def to_run_config(c: cfg.Config) -> dict[str, Any]:
    """The RunConfig document (plain data) for ``c`` (see the module docs for the mapping).

    Raises:
        ConfigError: a value the engine cannot run, naming the TOML key.
    """
    if any(v != 1.0 for v in c.sensor.scale):
        i = next(i for i, v in enumerate(c.sensor.scale) if v != 1.0)
        raise cfg.ConfigError(f"sensor.scale[{i}]", c.sensor.scale[i],
                              "1 (the engine has no calibration scale: scale the raw reading "
                              "in the sensor)")
    ctl = c.controller
    translational = [a for a in ctl.axes if a < 3]
    if not translational:
        raise cfg.ConfigError("controller.axes", [cfg.AXIS_NAMES[a] for a in ctl.axes],
                              "at least one translational axis (x, y or z): the engine's task "
                              "force axis")
    u = {ctl.u_max[a] for a in ctl.axes}
    if len(u) != 1:
        raise cfg.ConfigError("controller.u_max", list(ctl.u_max),
                              "one value on every controlled axis (the engine has one u_max)")
    u_max = u.pop()
    f = ctl.filter
    if f.kind == "none":
        filt: dict[str, Any] = {"kind": "none"}
    elif f.kind == "first_order":
        filt = {"kind": "first_order", "cutoff_hz": f.cutoff_hz}
    else:
        filt = {"kind": "fir", "cutoff_hz": f.cutoff_hz, "taps": f.taps, "window": f.window}
    virtual = c.cycle.clock == "virtual"
    rate = c.cycle.rate_hz
    s = c.safety
    w = c.bus.world
    if virtual:
        capacity = min(MAX_TELEMETRY_CAPACITY, math.ceil(_run_seconds(c) * rate) + 1024)
    else:
        capacity = _REALTIME_CAPACITY
    return {
        "rate_hz": rate,
        "clock": c.cycle.clock,
        "bus": "emulated" if c.bus.interface == "emulated" else {"interface": c.bus.interface},
        "arm": {
            "base_to_shoulder": c.arm.base_to_shoulder,
            "shoulder_to_elbow": c.arm.shoulder_to_elbow,
            "elbow_to_wrist": c.arm.elbow_to_wrist,
            "wrist_to_flange": c.arm.wrist_to_flange,
            "tool": c.arm.tool,
            "lower_deg": list(c.arm.lower_deg),
            "upper_deg": list(c.arm.upper_deg),
            "initial_deg": list(c.arm.initial_deg),
            "joint_speed_limit_deg_s": list(c.arm.joint_speed_limit_deg_s),
        },
        "sensor": {
            "rotation": [list(r) for r in c.sensor.rotation],
            "sign": c.sensor.sign,
            "bias": list(c.sensor.bias),
            "tare_samples": c.sensor.tare_samples,
        },
        "force_source": ({"kind": "external", "max_age_s": c.force_sensor.max_age}
                         if c.force_sensor.can else {"kind": "ethercat"}),
        "controller": {
            "law": ctl.law,
            "axes": [cfg.AXIS_NAMES[a] for a in ctl.axes],
            "m": list(ctl.m), "b": list(ctl.b), "k": list(ctl.k),
            "ki": [0.0] * 6 if ctl.law == "classical" else list(ctl.ki),
            "u_max": None if math.isinf(u_max) else u_max,
            "realization": ctl.realization,
            "filter": filt,
        },
        "force_axis": translational[0],
        "task": [_phase(p) for p in c.task.phases],
        "autostart": True,
        "safety": {
            "max_lost_frames": s.max_lost_frames,
            "max_wkc_errors": s.max_wkc_errors,
            "force_limit": list(s.force_limit),
            "sensor_range": list(s.sensor_range),
            "stuck_samples": s.stuck_samples,
            "sensor_counter_timeout": s.sensor_counter_timeout or None,
            "reference_speed": s.reference_speed,
            "reference_acceleration": s.reference_acceleration,
            "reference_angular_speed_deg_s": s.reference_angular_speed_deg_s,
            "reference_angular_acceleration_deg_s2": s.reference_angular_acceleration_deg_s2,
            "joint_limit_margin_deg": s.joint_limit_margin_deg,
            "watchdog_timeout": None if virtual else s.watchdog_timeout,
            "force_ramp_time": s.force_ramp_time,
            "retract_distance": s.retract_distance,
            "retract_speed": s.retract_speed,
        },
        "emulator": {
            "surface": _surface(w),
            "ke": w.ke,
            "force_noise": w.noise,
            "torque_noise": 0.0,
            "seed": w.seed,
            "encoder_counts_per_rev": w.encoder_counts_per_rev,
        },
        "telemetry_capacity": capacity,
        **({"pdu_timeout_ms": c.bus.pdu_timeout * 1e3} if c.bus.pdu_timeout > 0 else {}),
        "max_cycles": math.ceil(c.cycle.duration * rate - 1e-9) if c.cycle.duration > 0 else None,
        "rt": {
            "fifo_priority": c.cycle.fifo_priority or None,
            "cpus": list(c.cycle.cpus) or None,
            "lock_memory": c.cycle.lock_memory,
            "timer_slack_ns": c.cycle.timer_slack_ns or None,
        },
    }


def to_run_config_json(c: cfg.Config) -> str:
    """:func:`to_run_config` as JSON text (what ``iaac._core.Engine`` takes)."""
    return json.dumps(to_run_config(c))


def check_with_engine(c: cfg.Config) -> None:
    """The engine's own refusals of ``c``, without starting anything: the RunConfig is built and
    handed to the binding's validation (``iaac._core.Engine`` checks it in its constructor and
    starts nothing until ``start()``).

    Raises:
        ConfigError: what the mapping refuses, by TOML key.
        ValueError: what the engine refuses, by RunConfig key path (e.g. a rate whose period is
            not a whole number of µs, which the drives' interpolation period needs).
    """
    from iaac import _core

    _core.Engine(to_run_config_json(c))
