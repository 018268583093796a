"""The experiments of the paper's section 5 (Figs. 10–13) on the full stack.

Each run is what ``iaac run`` does with a configuration: the TOML keys (the embedded
default with a few of its keys changed) validated by the run configuration (the sampled-loop
stability check included) and run by the real-time engine
(:class:`iaac.run.engine.NativeEngine`) against the
in-process emulated arm (seven CiA 402 drives and the F/T sensor on an emulated EtherCAT bus,
the world of the arm and a unilateral contact) on the virtual clock. Only the supervisor's
heartbeat and recording are left out: the telemetry is drained from the engine directly (the
samples the supervisor would record).

Choices the paper leaves open, stated in the report:

* the force law: the paper's m = 1, b = 300, k = 0; ki = 5 for both experiments (section 5 gives
  ki only for the curved surface; the fixed-point experiment uses the same);
* the FIR: the default configuration's (15 taps, 50 Hz cutoff, Hamming, 7 samples of delay at
  1 kHz) — the paper names an FIR without its design. It is read two ways: in the loop (the law
  acts on the filtered force; the stability check adds its delay), and off-line ("to filter the
  data"): the loop runs without a filter and the FIR is applied to the recorded force afterwards
  (aligned by its group delay, exact for a linear-phase FIR);
* sensor noise: uniform ±0.2 N per force channel (the section 4 noise model), seed 1;
* sign: the law's ``f`` is the task-frame force, positive in compression. The emulated sensor,
  like the paper's, reads pressing as negative along its z axis (the flange points down); the
  configuration (rotation, sign) maps it to the task frame. The paper's
  ``fd = −10 + 10 cos(0.4πt)`` is in that sensor frame, so the task-frame ``fd`` is its negative,
  ``10 − 10 cos(0.4πt)``: pressing from 0 to 20 N with a 5 s period.

Fixed point: the probe approaches a flat surface 3 mm below it (5 mm/s, the law off until 1 N),
then holds ``xd`` while fd follows the cosine from its start. The approach meets the surface at
the 1 N contact threshold while fd(0) = 0: the first second of the hold is the initial
transient, left out of the band. Curved surface: the embedded default task unchanged (approach,
a quintic loading to 5 N held 2 s, then 100 mm along x over a 5 mm dip — half a sine of 200 mm
wavelength — at 5 N; at the task's end the engine's stop ramps fd to 0 in 0.5 s and retracts).

Measured per phase, on the force axis z: the error of the FIR-filtered measured force (the law's
own ``f``, what the paper plots) ``f − fd``, its maximum and RMS; the same of the unfiltered
measurement (the task-frame force before the filter); and, from a second run of the same
configuration with the noise off (where the sensor reads the contact force exactly), the error
of the contact force itself. The noise-free errors are compared with the analytic responses,
``F/Fd − 1`` of the sampled loop acting on the FIR-filtered force for the fixed point (the
paper's (17) has neither the sampling nor the filter, and the contact force leads the filtered
one by the filter's delay) and ``F/N`` (18, typo corrected) to the dip seen along the path,
with the contact stiffness the emulated arm really presents (the drives yield under load: fitted
from the noise-free fixed-point run) — on the drives' encoders, and once more on 2^24-count
encoders where the drives' whole-count targets no longer show.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

import numpy as np

from iaac import analysis
from iaac.errors import EngineError
from iaac.run import config, engine
from iaac.tools.reproduce._common import (
    STYLES,
    Advance,
    Claim,
    at_most,
    figure,
    fmt,
    legend_outside,
    no_progress,
    number,
    within,
)

#: The paper's error band for both experiments, N.
PAPER_BAND = 0.8
#: The fixed-point desired force in the task frame, N (the paper's −10 + 10 cos(0.4πt) negated).
FD_OFFSET, FD_AMPLITUDE, FD_FREQUENCY_HZ = 10.0, 10.0, 0.2
#: Periods of the fixed-point cosine (full run, quick run).
PERIODS_FULL, PERIODS_QUICK = 10, 3
#: Start of the fixed-point band, s of the hold: the initial transient before it.
TRANSIENT_S = 1.0
#: Ends of the curved-surface loading (the default hold's quintic), s of the hold.
LOADING_S = 1.0
#: Sensor noise, uniform ±N per force channel (the section 4 noise model).
NOISE = 0.2
#: How close the noise-free band must come to the analytic one for the derived claim to hold.
PREDICTION_RTOL = 0.25
#: The fine encoder of the third noise-free runs, counts per output revolution (2^24: one count
#: moves the contact force 32 times less than the drives' 2^19), so the quantization is gone.
FINE_COUNTS_PER_REV = 2**24
#: The fine-encoder fixed point is compared with the linear loop where fd ≥ this, N: at fd's
#: troughs (0 N) the unilateral contact opens (the measured force stays at 0 where the linear
#: model goes negative), which no linear analysis describes.
IN_CONTACT_FD_N = 1.0
#: The force axis (z) in the six-vectors.
Z = 2


@dataclasses.dataclass(frozen=True)
class Run:
    """One engine run: its configuration, the drained telemetry and what the engine reported."""

    config: config.Config
    samples: np.ndarray
    phase_starts_s: list[float]
    stop: dict[str, Any]
    bias: list[float]

    @property
    def t(self) -> np.ndarray:
        """Sample times, s of bus time."""
        return self.samples["time_ns"].astype(np.float64) * 1e-9

    @functools.cached_property
    def arm(self) -> Any:
        """The configured arm's kinematics, the probe as its tool (as the engine builds it)."""
        from iaac import SrsArm

        a = self.config.arm
        tool = np.eye(4)
        tool[2, 3] = a.tool
        return SrsArm(
            a.base_to_shoulder, a.shoulder_to_elbow, a.elbow_to_wrist, a.wrist_to_flange, tool=tool
        )

    @functools.cached_property
    def force(self) -> np.ndarray:
        """The task-frame force before the filter, N (x, y, z per sample): the engine's own
        transform ``sign · R_flange · R_sensor · (raw − bias)``, the flange rotation from the
        measured joints. With the noise off it is the contact force (to the sensor's 1 mN)."""
        rs = np.asarray(self.config.sensor.rotation) * self.config.sensor.sign
        d = self.samples["wrench_raw"][:, :3] - np.asarray(self.bias[:3])
        return np.array(
            [
                self.arm.forward(q)[:3, :3] @ rs @ v
                for q, v in zip(self.samples["q"], d, strict=True)
            ]
        )

    def phase(self, i: int) -> tuple[float, float]:
        """Start and end (bus time, s) of task phase ``i`` (the last ends at the task's end)."""
        starts = self.phase_starts_s
        end = starts[i + 1] if i + 1 < len(starts) else float(self.stop["at_ns"]) * 1e-9
        return starts[i], end


def _base(noise: float, in_loop_filter: bool = True) -> config.Config:
    """The embedded default configuration on the virtual clock with ``noise`` N sensor noise
    (and, with ``in_loop_filter`` False, no force filter in the loop)."""
    changes: dict[str, Any] = {
        "cycle": {"clock": "virtual"},
        "bus": {"emulator": {"sensor": {"force_noise": noise}}},
        "telemetry": {"png": False},
    }
    if not in_loop_filter:
        changes["controller"] = {"filter": {"kind": "none"}}
    return config.default().with_changes(changes)


def fixed_point_config(periods: int, noise: float, in_loop_filter: bool = True) -> config.Config:
    """A flat surface, the default approach, then a hold of ``periods`` cosine periods."""
    base = _base(noise, in_loop_filter)
    height = base.bus.emulator.world.surface.height
    approach = base.task.phases[0].to_dict()
    # 10 − 10 cos(ωt) = 10 + 10 sin(ωt − π/2)
    fd = {
        "kind": "sinusoid",
        "offset": FD_OFFSET,
        "amplitude": FD_AMPLITUDE,
        "frequency_hz": FD_FREQUENCY_HZ,
        "phase": -math.pi / 2.0,
    }
    return base.with_changes(
        {
            "bus": {"emulator": {"world": {"surface": {"kind": "plane", "height": height}}}},
            "task": {
                "phases": [
                    approach,
                    {"kind": "hold", "duration": periods / FD_FREQUENCY_HZ, "fd": fd},
                ]
            },
        }
    )


def curved_surface_config(noise: float, in_loop_filter: bool = True) -> config.Config:
    """The embedded default task (the paper's unknown curved surface), virtual clock."""
    return _base(noise, in_loop_filter)


def without_noise(c: config.Config) -> config.Config:
    """``c`` with the emulated sensor's noise off; its stuck-sensor check then goes off too
    (``stuck_samples = "auto"``: a noise-free sensor repeats its reading legitimately)."""
    return c.with_changes(
        {"bus": {"emulator": {"sensor": {"force_noise": 0.0, "torque_noise": 0.0}}}}
    )


def with_encoder(c: config.Config, counts_per_rev: int) -> config.Config:
    """``c`` with the emulated drives' encoders at ``counts_per_rev`` (the engine reads it
    from the drives' 0x608F)."""
    return c.with_changes(
        {"bus": {"emulator": {"drives": {"encoder_counts_per_rev": counts_per_rev}}}}
    )


def run_engine(c: config.Config, name: str) -> Run:
    """Run ``c`` on the native engine to its end; every telemetry sample, the phases, the stop.

    Raises:
        EngineError: the engine is not available, refused to start, or the run (called ``name``
            in the message) stopped before its task completed.
    """
    e = engine.open_engine(c)
    e.start()
    chunks = []
    while not e.join(0.05):
        chunks.append(e.drain())
    chunks.append(e.drain())
    stop = e.stop_reason() or {}
    starts = [ns * 1e-9 for ns in e.status()["phase_starts_ns"]]
    if stop.get("kind") != "completed" or len(starts) != len(c.task.phases):
        raise EngineError(
            f"section 5: the {name} run stopped before its end ({stop.get('kind')}: "
            f"{stop.get('message')}; {len(starts)} of {len(c.task.phases)} phases begun)"
        )
    bias = e.report["bias"] if isinstance(e, engine.NativeEngine) and e.report else [0.0] * 6
    return Run(c, np.concatenate(chunks), starts, stop, list(bias))


def band(t: np.ndarray, e: np.ndarray, a: float, b: float) -> dict[str, Any]:
    """max |e|, RMS and mean of ``e`` over a ≤ t < b."""
    s = (t >= a) & (t < b)
    if not s.any():
        return {"max_abs": None, "rms": None, "mean": None, "samples": 0}
    x = e[s]
    return {
        "max_abs": number(np.max(np.abs(x))),
        "rms": number(np.sqrt(np.mean(x * x))),
        "mean": number(np.mean(x)),
        "samples": int(s.sum()),
    }


def settling(t: np.ndarray, e: np.ndarray, a: float, b: float, within: float) -> float | None:
    """Time from ``a`` after which |e| stays within ``within`` until ``b``, s (None: never)."""
    s = (t >= a) & (t < b)
    ts, out = t[s], np.abs(e[s]) > within
    if not out.any():
        return 0.0
    last = int(np.flatnonzero(out)[-1])
    return None if last == ts.size - 1 else float(ts[last + 1] - a)


def _errors(noisy: Run, clean: Run) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(t, e) of the three error signals: filtered, unfiltered (noisy run), contact (clean run)."""
    fd = noisy.samples["fd"][:, Z]
    return {
        "filtered": (noisy.t, noisy.samples["wrench_filtered"][:, Z] - fd),
        "unfiltered": (noisy.t, noisy.force[:, Z] - fd),
        # no noise: the sensor reads the contact force (to its 1 mN resolution)
        "contact": (clean.t, clean.force[:, Z] - clean.samples["fd"][:, Z]),
    }


def _bands(
    errors: dict[str, tuple[np.ndarray, np.ndarray]], windows: dict[str, tuple[float, float]]
) -> dict[str, dict[str, Any]]:
    """Per window (phase), per signal: the band."""
    return {
        w: {sig: band(t, e, a, b) for sig, (t, e) in errors.items()}
        for w, (a, b) in windows.items()
    }


def effective_stiffness(r: Run) -> float:
    """The contact stiffness the arm presents, N/m: the slope of the contact force against the
    commanded tip height xr_z over the samples in contact (the drives yield under load, so it is
    below the surface's ke)."""
    f = r.force[:, Z]
    s = f > 1.0
    slope = np.polyfit(r.samples["xr"][s, Z], f[s], 1)[0]
    return float(-slope)


def position_quantum(r: Run, ke: float) -> dict[str, float]:
    """The contact force one encoder count moves, N: the drives' position resolution (the
    smallest step of the measured joints), through the largest z lever of the TCP Jacobian at
    the hold's mean pose, times the stiffness the arm presents."""
    q = r.samples["q"][r.t >= r.phase(1)[0]]
    d = np.abs(np.diff(q, axis=0))
    step = float(np.min(d[d > 0.0]))
    lever = float(np.max(np.abs(np.asarray(r.arm.jacobian(q.mean(axis=0)))[Z])))
    return {
        "encoder_step_rad": step,
        "counts_per_rev": 2.0 * math.pi / step,
        "tip_step_um": 1e6 * lever * step,
        "force_n": ke * lever * step,
    }


def filter_taps(c: config.Config) -> list[float]:
    """The loop's force filter as FIR coefficients (``[1]`` without a filter).

    Raises:
        ValueError: a first-order filter (not an FIR; section 5 runs the default FIR).
    """
    f = c.controller.filter
    if f.kind == "none":
        return [1.0]
    if f.kind != "fir":
        raise ValueError(
            f"controller.filter.kind = {f.kind!r}: section 5 predicts the loop "
            "with an FIR or no filter"
        )
    return list(_fir(c).taps)


def _fir(c: config.Config) -> Any:
    """The loop's FIR as the engine designs it."""
    from iaac import FirFilter

    f = c.controller.filter
    return FirFilter(f.cutoff_hz, c.rate_hz, f.taps, f.window)


def _prediction_fixed(
    c: config.Config, ke: float, t: np.ndarray, a: float, continuous: bool = False
) -> np.ndarray:
    """Noise-free fixed-point error of the contact force, from the hold's start (fd(0) = 0
    with zero slope; the contact's transient excluded): F/Fd − 1 of the sampled loop as the
    engine closes it — (14) with the one-sample measurement delay, acting on the FIR-filtered
    force (:func:`iaac.analysis.discrete_filtered_force_tf`), so the contact force leads fd by
    about the filter's delay — driven by fd. ``continuous``: the paper's (17) instead, which
    has neither the sampling nor the filter."""
    import control

    ctl = c.controller
    s = t >= a
    out = np.full(t.shape, math.nan)

    def fd(tt: np.ndarray) -> np.ndarray:
        return FD_OFFSET - FD_AMPLITUDE * np.cos(2.0 * math.pi * FD_FREQUENCY_HZ * tt)

    if continuous:
        sys = analysis.force_tf(ctl.m[Z], ctl.b[Z], ctl.k[Z], ctl.ki[Z], ke) - 1
        tt = t[s] - a
        out[s] = control.forced_response(sys, tt, fd(tt)).outputs
        return out
    dt = 1.0 / c.cycle.rate_hz
    sys = (
        analysis.discrete_filtered_force_tf(
            ctl.m[Z], ctl.b[Z], ctl.k[Z], ctl.ki[Z], ke, dt, filter_taps(c)
        )
        - 1
    )
    # The sampled loop runs on the cycle's grid from the hold's start; each sample takes the
    # grid point of its own time (a sample missing from the record leaves its point unused).
    k = np.rint((t[s] - a) / dt).astype(np.int64)
    grid = np.arange(int(k.max()) + 1) * dt
    out[s] = control.forced_response(sys, grid, fd(grid)).outputs[k]
    return out


def _prediction_dip(r: Run, ke: float, a: float, b: float) -> np.ndarray:
    """Noise-free move-phase error predicted by (18): F/N driven by the dip's height under the
    desired path, n(t) = h(xd_x(t)) (relative to its value at the move's start)."""
    import control

    ctl, w = r.config.controller, r.config.bus.emulator.world.surface
    s = (r.t >= a) & (r.t < b)
    tt = r.t[s] - a
    # the surface's s = 0 is the tip's x at the start pose, where the move starts
    x = r.samples["xd"][s, 0] - r.samples["xd"][s, 0][0]
    h = w.amplitude * np.sin(2.0 * math.pi * x / w.wavelength)
    sys = analysis.disturbance_tf(ctl.m[Z], ctl.b[Z], ctl.k[Z], ctl.ki[Z], ke)
    return np.asarray(control.forced_response(sys, tt, h - h[0]).outputs)


def fir_description(c: config.Config) -> dict[str, Any]:
    """The FIR in the loop: design, delay, attenuation."""
    ctl = c.controller
    f = ctl.filter
    fir = _fir(c)
    group = (f.taps - 1) / 2.0
    delay = 1 + math.ceil(group - 1e-9)
    return {
        "kind": f.kind,
        "taps": f.taps,
        "cutoff_hz": f.cutoff_hz,
        "window": f.window,
        "group_delay_samples": group,
        "group_delay_ms": 1e3 * group / c.rate_hz,
        "stopband_edge_hz": fir.stopband_edge_hz,
        "stopband_attenuation_db": fir.stopband_attenuation_db,
        "loop_delay_samples": delay,
        # the largest stable ki at the surface's ke: with the filter read as a pure delay,
        # and the exact loop with the FIR in its feedback (what the configuration checks)
        "ki_bound_at_loop_delay": analysis.discrete_ki_bound(
            ctl.m[Z], ctl.b[Z], ctl.k[Z], c.bus.emulator.world.ke, 1.0 / c.cycle.rate_hz, delay
        ),
        "ki_bound_filtered": analysis.discrete_filtered_ki_bound(
            ctl.m[Z],
            ctl.b[Z],
            ctl.k[Z],
            c.bus.emulator.world.ke,
            1.0 / c.cycle.rate_hz,
            taps=list(fir.taps),
        ),
    }


def offline_filtered(r: Run, taps: list[float]) -> np.ndarray:
    """The run's task-frame force z (before any filter) filtered off-line by the FIR ``taps``
    and aligned by its group delay (exact for a linear-phase FIR): each sample's estimate of
    the force; the last samples, with no future data, are NaN."""
    y = np.convolve(r.force[:, Z], np.asarray(taps, dtype=float))[: r.t.size]
    d = (len(taps) - 1) // 2
    return np.concatenate([y[d:], np.full(d, math.nan)])


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 9


def _engine_runs(periods: int, advance: Advance) -> dict[str, Run]:
    """Every engine run of the part, by name."""
    fixed, surface = fixed_point_config(periods, NOISE), curved_surface_config(NOISE)
    specs = (
        ("fp_noisy", f"fixed point, {periods} periods, ±0.2 N noise", "fixed-point", fixed),
        ("fp_clean", "fixed point without noise", "noise-free fixed-point", without_noise(fixed)),
        ("cs_noisy", "curved surface, ±0.2 N noise (the default task)", "curved-surface", surface),
        (
            "cs_clean",
            "curved surface without noise",
            "noise-free curved-surface",
            without_noise(surface),
        ),
        (
            "fp_fine",
            f"fixed point without noise, {FINE_COUNTS_PER_REV} counts/rev encoders",
            "fine-encoder fixed-point",
            with_encoder(without_noise(fixed), FINE_COUNTS_PER_REV),
        ),
        (
            "cs_fine",
            f"curved surface without noise, {FINE_COUNTS_PER_REV} counts/rev encoders",
            "fine-encoder curved-surface",
            with_encoder(without_noise(surface), FINE_COUNTS_PER_REV),
        ),
        (
            "fp_nofilter",
            "fixed point, ±0.2 N noise, no filter in the loop",
            "unfiltered fixed-point",
            fixed_point_config(periods, NOISE, in_loop_filter=False),
        ),
        (
            "cs_nofilter",
            "curved surface, ±0.2 N noise, no filter in the loop",
            "unfiltered curved-surface",
            curved_surface_config(NOISE, in_loop_filter=False),
        ),
    )
    runs = {}
    for key, what, name, c in specs:
        advance(f"section 5: {what} (engine, virtual clock)")
        runs[key] = run_engine(c, name)
    return runs


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Both experiments, with and without noise, with the FIR in the loop and off-line; draws
    Figs. 10, 12, 13 and the path over the surface."""
    runs = _engine_runs(PERIODS_QUICK if quick else PERIODS_FULL, advance)
    ke_eff = effective_stiffness(runs["fp_clean"])
    quantum = position_quantum(runs["fp_clean"], ke_eff)
    fixed = _fixed_results(runs["fp_noisy"], runs["fp_clean"], ke_eff)
    surface = _surface_results(runs["cs_noisy"], runs["cs_clean"], ke_eff)
    fine = _fine_results(runs["fp_fine"], runs["cs_fine"])
    taps = filter_taps(runs["fp_noisy"].config)
    offline = {
        "fixed_point": _offline_fixed(runs["fp_nofilter"], taps),
        "curved_surface": _offline_surface(runs["cs_nofilter"], taps),
    }
    advance("section 5: figures")
    figs = [
        figure(out / "fig10.png", lambda axes: _draw_fixed(axes, runs), nrows=2, size=(12.0, 7.0)),
        figure(
            out / "fig12.png",
            lambda axes: _draw_given(axes, runs["cs_noisy"]),
            nrows=3,
            sharex=True,
            size=(10.0, 7.5),
        ),
        figure(
            out / "fig13.png",
            lambda axes: _draw_surface(axes, runs, surface),
            nrows=2,
            sharex=True,
            size=(12.0, 7.0),
        ),
        figure(
            out / "section5_path.png",
            lambda axes: _draw_path(axes, runs["cs_noisy"]),
            nrows=2,
            sharex=True,
            size=(10.0, 7.0),
        ),
    ]
    fixed["figure"], surface["figure"] = figs[0], figs[2]
    c = runs["fp_noisy"].config
    ctl = c.controller
    return {
        "stack": "the configuration, the real-time engine and an emulated EtherCAT bus (7 CiA "
        "402 drives, the F/T sensor, the arm's world) on the virtual clock",
        "rate_hz": c.cycle.rate_hz,
        "gains": {
            "m": ctl.m[Z],
            "b": ctl.b[Z],
            "k": ctl.k[Z],
            "ki": ctl.ki[Z],
            "u_max": ctl.u_max[Z],
            "realization": ctl.realization,
        },
        "fir": fir_description(c),
        "noise_n": c.bus.emulator.sensor.force_noise,
        "seed": c.bus.emulator.sensor.seed,
        "ke": c.bus.emulator.world.ke,
        "ke_effective": ke_eff,
        "position_quantum": quantum,
        "fine_encoder": fine,
        "sign": "task frame, positive in compression; the paper's sensor-frame fd is negated",
        "fixed_point": fixed,
        "curved_surface": surface,
        "offline_fir": offline,
        "paper_band_n": PAPER_BAND,
        "figures": figs,
    }


def _maybe(x: float | None) -> float | None:
    return None if x is None else number(x)


def _stop(r: Run) -> dict[str, Any]:
    return {"kind": r.stop.get("kind"), "message": r.stop.get("message")}


def _fixed_results(noisy: Run, clean: Run, ke_eff: float) -> dict[str, Any]:
    a, b = noisy.phase(1)
    ca, cb = clean.phase(1)
    errors = _errors(noisy, clean)
    # each run's own hold window (the clean run meets the surface at its own time)
    windows = {"transient": (a, a + TRANSIENT_S), "tracking": (a + TRANSIENT_S, b)}
    bands = _bands(errors, windows)
    t, e = errors["contact"]
    bands["transient"]["contact"] = band(t, e, ca, ca + TRANSIENT_S)
    bands["tracking"]["contact"] = band(t, e, ca + TRANSIENT_S, cb)
    pred = _prediction_fixed(clean.config, ke_eff, t, ca)
    s = (t >= ca + TRANSIENT_S) & (t < cb)
    p = clean.config.task.phases[1]
    tf, ef = errors["filtered"]
    return {
        "settling_s": _maybe(settling(tf, ef, a, b, PAPER_BAND)),
        "setup": {
            "surface": "flat, 3 mm below the probe",
            "fd_task_frame": "10 − 10 cos(0.4πt)",
            "fd_paper": "−10 + 10 cos(0.4πt)",
            "periods": round(p.duration * FD_FREQUENCY_HZ),
            "hold_s": p.duration,
            "transient_s": TRANSIENT_S,
        },
        "phases_s": {"noisy": [a, b], "clean": [ca, cb]},
        "bands": bands,
        "prediction": {
            "max_abs": number(np.nanmax(np.abs(pred[s]))),
            "continuous_17_max_abs": number(
                np.nanmax(
                    np.abs(_prediction_fixed(clean.config, ke_eff, t, ca, continuous=True)[s])
                )
            ),
            "model": "F/Fd − 1 of the sampled loop (14) acting on the FIR-filtered "
            "force, ke_effective, driven by fd",
        },
        "contact_lost_fraction": number(np.mean(clean.samples["wrench_filtered"][s, Z] <= 0.0)),
        "stops": {"noisy": _stop(noisy), "clean": _stop(clean)},
    }


def _fine_results(fixed: Run, surface: Run) -> dict[str, Any]:
    """The noise-free runs on fine encoders: the contact-force error of the fixed point's
    tracking and of the move, against the predictions with the stiffness fitted from the fine
    fixed-point run."""
    ke = effective_stiffness(fixed)
    a, b = fixed.phase(1)
    t = fixed.t
    fd = fixed.samples["fd"][:, Z]
    e = fixed.force[:, Z] - fd
    tracking = (t >= a + TRANSIENT_S) & (t < b)
    s = tracking & (fd >= IN_CONTACT_FD_N)
    pred = _prediction_fixed(fixed.config, ke, t, a)
    ma, mb = surface.phase(2)
    dip = band(surface.t, surface.force[:, Z] - surface.samples["fd"][:, Z], ma, mb)
    quantum = position_quantum(fixed, ke)
    return {
        "counts_per_rev": quantum["counts_per_rev"],
        "force_quantum_n": quantum["force_n"],
        "ke_effective": ke,
        "fixed_point": {
            "contact": band(t[s], e[s], a + TRANSIENT_S, b),
            "prediction_max_abs": number(np.nanmax(np.abs(pred[s]))),
            "window": f"the tracking window where fd ≥ {IN_CONTACT_FD_N:g} N",
            "troughs_left_out": number(1.0 - s.sum() / tracking.sum()),
            "max_abs_with_troughs": number(np.max(np.abs(e[tracking]))),
        },
        "curved_surface": {
            "contact": dip,
            "prediction_move_max_abs": number(np.max(np.abs(_prediction_dip(surface, ke, ma, mb)))),
        },
    }


def _surface_results(noisy: Run, clean: Run, ke_eff: float) -> dict[str, Any]:
    errors = _errors(noisy, clean)
    names = [p.kind for p in noisy.config.task.phases]
    hold, move = noisy.phase(1), noisy.phase(2)
    windows = {
        "loading": (hold[0], hold[0] + LOADING_S),
        "hold": (hold[0] + LOADING_S, hold[1]),
        "move": move,
    }
    bands = _bands(errors, windows)
    ch, cm = clean.phase(1), clean.phase(2)
    t, e = errors["contact"]
    for w, (a, b) in (
        ("loading", (ch[0], ch[0] + LOADING_S)),
        ("hold", (ch[0] + LOADING_S, ch[1])),
        ("move", cm),
    ):
        bands[w]["contact"] = band(t, e, a, b)
    yp = _prediction_dip(clean, ke_eff, *cm)
    x = clean.samples["xd"][(clean.t >= cm[0]) & (clean.t < cm[1]), 0]
    w = clean.config.bus.emulator.world.surface
    tf, ef = errors["filtered"]
    return {
        "settling_s": _maybe(settling(tf, ef, hold[0], move[1], PAPER_BAND)),
        "setup": {
            "surface": f"a {w.amplitude * 1e3:g} mm dip, half a sine of "
            f"{w.wavelength * 1e3:g} mm wavelength (h = −gap + A sin(2πx/λ), "
            f"gap {-w.height * 1e3:g} mm)",
            "phases": names,
            "fd_n": 5.0,
            "move_mm": 1e3 * float(abs(x[-1] - x[0])),
            "move_s": float(cm[1] - cm[0]),
        },
        "phases_s": {"noisy": noisy.phase_starts_s, "clean": clean.phase_starts_s},
        "contact_s": noisy.phase(1)[0] - noisy.phase(0)[0],
        "bands": bands,
        "prediction": {
            "move_max_abs": number(np.max(np.abs(yp))),
            "model": "F/N (18) with ke_effective, driven by the dip under xd",
        },
        "ex_range_mm": [
            1e3 * float(np.min(noisy.samples["ex"][:, Z])),
            1e3 * float(np.max(noisy.samples["ex"][:, Z])),
        ],
        "stops": {"noisy": _stop(noisy), "clean": _stop(clean)},
    }


def _offline_fixed(r: Run, taps: list[float]) -> dict[str, Any]:
    a, b = r.phase(1)
    fd = r.samples["fd"][:, Z]
    return {
        "filtered": band(r.t, offline_filtered(r, taps) - fd, a + TRANSIENT_S, b),
        "contact_unfiltered": band(r.t, r.force[:, Z] - fd, a + TRANSIENT_S, b),
        "stop": _stop(r),
    }


def _offline_surface(r: Run, taps: list[float]) -> dict[str, Any]:
    a, b = r.phase(2)
    fd = r.samples["fd"][:, Z]
    return {
        "filtered": band(r.t, offline_filtered(r, taps) - fd, a, b),
        "contact_unfiltered": band(r.t, r.force[:, Z] - fd, a, b),
        "stop": _stop(r),
    }


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------


def _shade(ax: Any) -> None:
    ax.axhspan(-PAPER_BAND, PAPER_BAND, color="grey", alpha=0.25, label="the paper's ±0.8 N")


def _draw_fixed(axes: Any, runs: dict[str, Run]) -> None:
    noisy, clean = runs["fp_noisy"], runs["fp_clean"]
    a, b = noisy.phase(1)
    s = (noisy.t >= a) & (noisy.t < b)
    t = noisy.t[s] - a
    fd = noisy.samples["fd"][s, Z]
    ax = axes[0, 0]
    ax.plot(t, noisy.force[s, Z], color="C7", lw=0.4, label="measured (unfiltered)")
    ax.plot(
        t,
        noisy.samples["wrench_filtered"][s, Z],
        lw=0.8,
        **STYLES[0],
        label="measured, FIR-filtered (the law's f)",
    )
    ax.plot(t, fd, lw=1.0, **STYLES[1] | {"color": "C3"}, label="desired fd = 10 − 10 cos(0.4πt)")
    ax.set_ylabel("force, task frame, pressing > 0 (N)")
    ax.set_title("(a) tracking force (the paper's sensor frame reads it negated)", fontsize=10)
    ax = axes[1, 0]
    _shade(ax)
    ax.plot(
        t,
        noisy.samples["wrench_filtered"][s, Z] - fd,
        lw=0.6,
        **STYLES[0],
        label="FIR-filtered f − fd (±0.2 N noise)",
    )
    ca, cb = clean.phase(1)
    cs = (clean.t >= ca) & (clean.t < cb)
    ax.plot(
        clean.t[cs] - ca,
        clean.force[cs, Z] - clean.samples["fd"][cs, Z],
        lw=0.8,
        **STYLES[1],
        label="contact force − fd (noise off)",
    )
    ax.axvline(TRANSIENT_S, color="k", lw=0.8, ls=":", label="end of the initial transient")
    ax.set_xlabel("time since contact (s)")
    ax.set_ylabel("force error (N)")
    ax.set_title("(b) tracking force error", fontsize=10)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        legend_outside(ax)


def _phase_marks(ax: Any, r: Run, t0: float, names: list[str]) -> None:
    """The task's phases and the engine's stop (fd ramped to 0, then the retract), labelled at
    the top of the axis, below the title."""
    starts = [x - t0 for x in r.phase_starts_s]
    stop = float(r.stop["at_ns"]) * 1e-9 - t0
    ramp = r.config.safety.force_ramp_time
    marks = [*zip(starts, names, strict=True), (stop, "stop: fd → 0"), (stop + ramp, "retract")]
    for x, name in marks:
        ax.axvline(x, color="k", lw=0.6, ls=":")
        ax.annotate(
            name,
            (x, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -2),
            textcoords="offset points",
            va="top",
            ha="left",
            fontsize=7,
            rotation=90,
        )


def _draw_given(axes: Any, r: Run) -> None:
    t0 = r.phase(0)[0]
    s = r.t >= t0  # the task's samples (before it the engine brings the bus up)
    t = r.t[s] - t0
    xd, x0 = r.samples["xd"][s], r.samples["xd"][s][0]
    names = [p.kind for p in r.config.task.phases]
    for ax, letter, (y, label, unit) in zip(
        axes.flat,
        "abc",
        (
            ((xd[:, 0] - x0[0]) * 1e3, "desired position xd, x − x0 (along the move)", "mm"),
            ((xd[:, Z] - x0[Z]) * 1e3, "desired position xd, z − z0 (height)", "mm"),
            (r.samples["fd"][s, Z], "desired force fd, z", "N"),
        ),
        strict=True,
    ):
        ax.plot(t, y, lw=1.2, **STYLES[0], label=label)
        ax.set_ylabel(f"{label.split(',')[0]} ({unit})")
        ax.set_title(f"({letter}) {label}", fontsize=10)
        ax.grid(alpha=0.3)
        _phase_marks(ax, r, t0, names)
    axes[-1, 0].set_xlabel("time since the task's start (s)")


def _draw_surface(axes: Any, runs: dict[str, Run], res: dict[str, Any]) -> None:
    noisy, clean = runs["cs_noisy"], runs["cs_clean"]
    t0 = noisy.phase(0)[0]
    t = noisy.t - t0
    fd = noisy.samples["fd"][:, Z]
    names = res["setup"]["phases"]
    ax = axes[0, 0]
    ax.plot(t, noisy.force[:, Z], color="C7", lw=0.4, label="measured (unfiltered)")
    ax.plot(t, noisy.samples["wrench_filtered"][:, Z], lw=0.8, **STYLES[0], label="FIR-filtered f")
    ax.plot(t, fd, lw=1.0, **STYLES[1] | {"color": "C3"}, label="desired fd")
    ax.set_ylabel("force (N)")
    ax.set_title("(a) tracking force on the unknown surface", fontsize=10)
    ax = axes[1, 0]
    _shade(ax)
    on = fd != 0.0
    ax.plot(
        t[on],
        (noisy.samples["wrench_filtered"][:, Z] - fd)[on],
        lw=0.6,
        **STYLES[0],
        label="FIR-filtered f − fd",
    )
    ct = clean.t - clean.phase(0)[0]
    con = clean.samples["fd"][:, Z] != 0.0
    ax.plot(
        ct[con],
        (clean.force[:, Z] - clean.samples["fd"][:, Z])[con],
        lw=0.8,
        **STYLES[1],
        label="contact force − fd (noise off)",
    )
    ax.set_ylabel("force error (N)")
    ax.set_title("(b) tracking force error, where fd ≠ 0", fontsize=10)
    for ax in axes.flat:
        _phase_marks(ax, noisy, t0, names)
        ax.grid(alpha=0.3)
        legend_outside(ax)
    axes[1, 0].set_xlabel("time since the task's start (s)")


def _draw_path(axes: Any, r: Run) -> None:
    a, b = r.phase(2)
    s = (r.t >= a) & (r.t < b)
    # the start pose's tip (xd when the task starts): the surface is placed relative to it
    first = int(np.searchsorted(r.t, r.phase(0)[0]))
    x0, z0 = r.samples["xd"][first, 0], r.samples["xd"][first, Z]
    x = (r.samples["xd"][s, 0] - x0) * 1e3
    w = r.config.bus.emulator.world.surface
    xs = np.linspace(min(x.min(), 0.0), max(x.max(), 0.0), 400)
    h = w.height + w.amplitude * np.sin(2.0 * math.pi * xs * 1e-3 / w.wavelength)
    ax = axes[0, 0]
    ax.plot(xs, h * 1e3, "k-", lw=1.2, label="surface h(x), a 5 mm dip (unknown to the law)")
    ax.plot(
        x,
        (r.samples["xr"][s, Z] - z0) * 1e3,
        lw=1.0,
        **STYLES[0],
        label="reference path xr_z = xd_z + ex",
    )
    ax.plot(
        x,
        (r.samples["xd"][s, Z] - z0) * 1e3,
        lw=1.0,
        **STYLES[1] | {"color": "C3"},
        label="desired xd_z",
    )
    ax.set_ylabel("height z − z0 (mm)")
    ax.set_title("(a) the path over the surface during the move", fontsize=10)
    ax = axes[1, 0]
    ax.plot(x, r.samples["ex"][s, Z] * 1e3, lw=1.0, **STYLES[0], label="ex_z")
    ax.set_ylabel("correction ex_z (mm)")
    ax.set_title("(b) the admittance's correction ex = xr − xd (11)", fontsize=10)
    ax.set_xlabel("position along the move, x − x0 (mm; the move runs toward the base)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        legend_outside(ax)


# --------------------------------------------------------------------------------------------------
# Claims: pure functions of the measured results
# --------------------------------------------------------------------------------------------------


def _signed(x: float) -> str:
    """``x`` to 0.1 with its sign, a typographic minus."""
    return f"{x:+.1f}".replace("-", "−")


def _b(x: dict[str, Any]) -> str:
    return f"max {fmt(x['max_abs'], '.3f')} N, RMS {fmt(x['rms'], '.3f')} N"


_BAND_TOL = f"max |error| ≤ {PAPER_BAND:g} N over the window"


def _band_claims(r: dict[str, Any]) -> list[Claim]:
    fx, cs, fir, off = r["fixed_point"], r["curved_surface"], r["fir"], r["offline_fir"]
    ft = fx["bands"]["tracking"]
    mv, hd = cs["bands"]["move"], cs["bands"]["hold"]
    filt = (
        f"the FIR ({fir['taps']} taps, {fir['cutoff_hz']:g} Hz, {fir['window']}, "
        f"{fir['group_delay_ms']:g} ms delay)"
    )
    fixed_quote = (
        "“The tracking error is ±0.8N, and the tracking effect is good” (fd = −10 + "
        "10 cos(0.4πt), the FIR filtering the noise)"
    )
    surface_quote = "“In the unknown surface stage, the error is expected to be within ±0.8N”"
    return [
        Claim(
            id="section5.fixed_point",
            section=7,
            ref="§5, Fig. 10",
            claim=fixed_quote,
            reading=f"the error of the filtered force the law acts on, {filt} in the loop, "
            f"after the first {TRANSIENT_S:g} s of contact",
            measurement=f"{fx['setup']['periods']} periods: FIR-filtered f − fd "
            f"{_b(ft['filtered'])};"
            f" unfiltered measurement {_b(ft['unfiltered'])}; contact force with "
            f"the noise off {_b(ft['contact'])}; initial transient peak "
            f"{fmt(fx['bands']['transient']['filtered']['max_abs'], '.2f')} N",
            tolerance=_BAND_TOL,
            models={"the full stack": at_most(ft["filtered"]["max_abs"], PAPER_BAND)},
            why=f"m 1, b 300, k 0, ki {r['gains']['ki']:g} (the paper gives no ki here), "
            f"±{r['noise_n']:g} N noise; fd read in the task frame as 10 − 10 cos(0.4πt). "
            "The band is mostly the drives' whole-count targets (the noise-free run) plus "
            "the noise the FIR leaves",
        ),
        Claim(
            id="section5.fixed_point_offline",
            section=7,
            ref="§5, Fig. 10",
            claim=fixed_quote,
            reading="the FIR applied off-line to the recorded force, the loop running without "
            "a filter",
            measurement=f"off-line filtered data − fd {_b(off['fixed_point']['filtered'])}; the "
            f"unfiltered measurement {_b(off['fixed_point']['contact_unfiltered'])}",
            tolerance=_BAND_TOL,
            models={
                "the full stack": at_most(off["fixed_point"]["filtered"]["max_abs"], PAPER_BAND)
            },
            why="without the filter's delay in the loop the law acts on the noisy force: the "
            "contact force carries more of the noise, the off-line FIR removes what lies "
            "above its cutoff from what is plotted",
        ),
        Claim(
            id="section5.curved_surface",
            section=7,
            ref="§5, Fig. 13",
            claim=surface_quote,
            reading=f"the error of the filtered force during the move over the unknown "
            f"surface, 5 N, ki = 5, {filt} in the loop",
            measurement=f"the default task of `iaac run`, {cs['setup']['move_mm']:.0f} mm in "
            f"{cs['setup']['move_s']:.0f} s: FIR-filtered f − fd "
            f"{_b(mv['filtered'])};"
            f" unfiltered {_b(mv['unfiltered'])}; contact force with the noise "
            f"off {_b(mv['contact'])}",
            tolerance=_BAND_TOL,
            models={"the full stack": at_most(mv["filtered"]["max_abs"], PAPER_BAND)},
            why=f"{cs['setup']['surface']}; the law never sees the surface: ex follows it "
            f"(ex_z from {_signed(cs['ex_range_mm'][0])} to {_signed(cs['ex_range_mm'][1])} "
            f"mm). The dip alone costs ≈ (b/ki)·n̈ (predicted by (18): "
            f"{fmt(cs['prediction']['move_max_abs'], '.3f')} N)",
        ),
        Claim(
            id="section5.curved_surface_offline",
            section=7,
            ref="§5, Fig. 13",
            claim="“in order to obtain the original signal, this paper uses a finite impulse "
            "response filter FIR to filter the data. In the unknown surface stage, the "
            "error is expected to be within ±0.8N”",
            reading="the FIR applied off-line to the recorded force, the loop running without "
            "a filter, during the move",
            measurement=f"off-line filtered data − fd {_b(off['curved_surface']['filtered'])}; "
            f"unfiltered {_b(off['curved_surface']['contact_unfiltered'])}",
            tolerance=_BAND_TOL,
            models={
                "the full stack": at_most(off["curved_surface"]["filtered"]["max_abs"], PAPER_BAND)
            },
            why="as for the fixed point",
        ),
        Claim(
            id="section5.curved_surface_hold",
            section=7,
            ref="§5, Fig. 12",
            claim="“the fixed-point constant force control is used to make the robotic arm "
            "reach a stable constant force and then start to walk a straight line”",
            reading="before the move, the force settles at 5 N within the paper's ±0.8 N",
            measurement=f"loading 0 → 5 N in {LOADING_S:g} s from contact, then held: "
            f"FIR-filtered f − fd {_b(hd['filtered'])}; contact force (noise off) "
            f"{_b(hd['contact'])}; loading peak "
            f"{fmt(cs['bands']['loading']['filtered']['max_abs'], '.2f')} N",
            tolerance=_BAND_TOL,
            models={"the full stack": at_most(hd["filtered"]["max_abs"], PAPER_BAND)},
            why="the integral removes the steady error (F/Fd(0) = 1); the loading peak is the "
            "approach's contact (the law comes on at 1 N, moving at 5 mm/s) meeting the "
            "quintic",
        ),
    ]


def _prediction_claim(r: dict[str, Any]) -> Claim:
    fx, cs, qu, fn, fir = (
        r["fixed_point"],
        r["curved_surface"],
        r["position_quantum"],
        r["fine_encoder"],
        r["fir"],
    )
    ft, mv = fx["bands"]["tracking"], cs["bands"]["move"]
    step2 = 2 * qu["force_n"]
    models = {
        "fine encoders": within(
            fn["fixed_point"]["contact"]["max_abs"],
            fn["fixed_point"]["prediction_max_abs"],
            PREDICTION_RTOL,
        )
        and within(
            fn["curved_surface"]["contact"]["max_abs"],
            fn["curved_surface"]["prediction_move_max_abs"],
            PREDICTION_RTOL,
        ),
        "the drives' encoders": at_most(
            ft["contact"]["max_abs"], fx["prediction"]["max_abs"] + step2
        )
        and at_most(mv["contact"]["max_abs"], cs["prediction"]["move_max_abs"] + step2),
    }
    return Claim(
        id="section5.prediction",
        section=7,
        ref="(17), (18)",
        claim="“The steady-state and dynamic performance of the integral adaptive admittance "
        "control algorithm can be analyzed by the Laplace transform”",
        reading="on the full stack, the noise-free error is the analytic loop's: F/Fd − 1 at the "
        "fixed point (the sampled loop with its FIR), F/N (18) on the dip",
        measurement=(
            f"fine encoders ({fn['counts_per_rev']:.0f} counts/rev): fixed point "
            f"(fd ≥ {IN_CONTACT_FD_N:g} N) "
            f"{fmt(fn['fixed_point']['contact']['max_abs'], '.3f')}"
            f" N against {fmt(fn['fixed_point']['prediction_max_abs'], '.3f')} N; dip "
            f"{fmt(fn['curved_surface']['contact']['max_abs'], '.3f')} N against "
            f"{fmt(fn['curved_surface']['prediction_move_max_abs'], '.3f')} N. "
            "The drives' "
            f"{qu['counts_per_rev']:.0f} counts/rev: fixed point "
            f"{fmt(ft['contact']['max_abs'], '.3f')} N, dip "
            f"{fmt(mv['contact']['max_abs'], '.3f')} N; one count = "
            f"{fmt(qu['tip_step_um'], '.2f')} µm of tip height = "
            f"{fmt(qu['force_n'], '.3f')} N"
        ),
        tolerance=f"fine encoders: within {PREDICTION_RTOL:.0%} of the prediction; the drives' "
        "encoders: at most the prediction plus two counts",
        models=models,
        why=(
            f"the law acts on the FIR-filtered force, so the contact force leads fd by about "
            f"the filter's {fir['group_delay_ms']:g} ms: the sampled loop with the filter "
            f"predicts {fmt(fx['prediction']['max_abs'], '.3f')} N at the fixed point where (17), "
            f"which has neither, gives {fmt(fx['prediction']['continuous_17_max_abs'], '.3f')} N. "
            f"The drives take their targets in whole encoder counts (a sawtooth of up to "
            f"{fmt(qu['force_n'], '.2f')} N), gone with the fine encoders. The predictions use "
            f"the stiffness the arm presents, {r['ke_effective']:.0f} N/m (the drives yield "
            f"under load) instead of the surface's {r['ke']:g} N/m. Where fd < "
            f"{IN_CONTACT_FD_N:g} N the contact opens "
            f"({100 * fn['fixed_point']['troughs_left_out']:.0f} "
            f"% of the samples, left out; the error there reaches "
            f"{fmt(fn['fixed_point']['max_abs_with_troughs'], '.3f')} N)"
        ),
    )


def claims(r: dict[str, Any]) -> list[Claim]:
    """Every row of the section 5 part."""
    return [*_band_claims(r), _prediction_claim(r)]


#: What each band's window is, for the report's table.
WINDOWS = {
    "transient": f"transient: the hold's first {TRANSIENT_S:g} s",
    "tracking": "tracking: the rest of the hold",
    "loading": f"loading: the hold's first {LOADING_S:g} s (quintic to 5 N)",
    "hold": "hold: 5 N until the move",
    "move": "move: 5 N over the dip",
}


def table(r: dict[str, Any]) -> str:
    """Markdown table: per experiment and phase, the three error signals' bands."""
    lines = [
        "| experiment | window | FIR-filtered f − fd: max / RMS (N) | unfiltered: max / "
        "RMS (N) | contact force, noise off: max / RMS (N) |",
        "|---|---|---|---|---|",
    ]
    for exp, key in (("fixed point", "fixed_point"), ("curved surface", "curved_surface")):
        for phase, sig in r[key]["bands"].items():
            cells = [
                f"{fmt(sig[s]['max_abs'], '.3f')} / {fmt(sig[s]['rms'], '.3f')}"
                for s in ("filtered", "unfiltered", "contact")
            ]
            lines.append(f"| {exp} | {WINDOWS[phase]} | " + " | ".join(cells) + " |")
    for exp, key, phase in (
        ("fixed point", "fixed_point", "tracking"),
        ("curved surface", "curved_surface", "move"),
    ):
        o = r["offline_fir"][key]
        lines.append(
            f"| {exp}, no filter in the loop | {WINDOWS[phase]} | "
            f"{fmt(o['filtered']['max_abs'], '.3f')} / {fmt(o['filtered']['rms'], '.3f')}"
            f" (FIR off-line) | {fmt(o['contact_unfiltered']['max_abs'], '.3f')} / "
            f"{fmt(o['contact_unfiltered']['rms'], '.3f')} | — |"
        )
    return "\n".join(lines)
