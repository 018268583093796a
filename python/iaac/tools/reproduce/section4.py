"""The simulation of the paper's section 4 (Figs. 6–9): IAAC against the traditional velocity form.

The choices the paper leaves open, stated here and in the report:

* control period T = 1 ms; contact stiffness ke = 27 000 N/m, unilateral (the surface cannot
  pull: the noisy runs lift off briefly while fd is still below the noise early in the
  loading, and the unstable runs bounce off), ideal position tracking with the one-sample delay;
* surface xe(t): fixed (0) for 10 s, then 10 mm · sin(2π · 0.1 Hz · t) — "±10 mm", with the
  curvature jump at 10 s (the slope jumps from 0 to A·ω = 6.3 mm/s there);
* desired force: a quintic from 0 to 5 N over 0–10 s, then constant 5 N;
* noise: uniform ±0.2 N added to the measured force (seed 1).

The filter. "The noise-contaminated data is restored through a low-pass filter" (§4), and
section 5 names an FIR, "to filter the data". A filter in the loop acts through its whole
transfer function; each candidate is checked on the exact sampled loop with that filter in its
feedback (:func:`iaac.analysis.discrete_filtered_ki_bound`), not on a pure delay. The loop runs
with a first-order low-pass at 20 Hz; the 31-tap FIR at 20 Hz in the loop allows ki up to about
4 only (the section 4 ki = 20 oscillates: shown, and ki = 1 with it converges). The other reading
— the FIR applied off-line to the recorded data, the loop running without a filter — has its own
rows.

Phases of the force error e = f − fd (true contact force): fixed position 0–10 s; recovery after
the jump 10–20 s; sinusoidal surface 20–30 s (steady band). The steady band is compared with
``A |F/N(jω)|`` (18, numerator corrected). A sweep of the surface's frequency (bilateral spring,
so that the contact does not open) compares the two laws where the paper says IAAC is "obviously
better": when the frequency is high.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

import iaac
from iaac import analysis
from iaac.tools.reproduce._common import (
    DT,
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

KE = 27_000.0
AMPLITUDE = 0.01
FREQUENCY_HZ = 0.1
JUMP_AT = 10.0
DURATION = 30.0
FORCE = 5.0
NOISE = 0.2
SEED = 1
PAPER_BAND = 0.1

#: IAAC gains of section 4 and the traditional velocity form of Fig. 8.
IAAC = {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 20.0}
TRADITIONAL = {"m": 0.4, "b": 60.0, "eta": 0.5}

#: Cutoff of the first-order low-pass in the noisy runs (Hz).
CHOSEN_CUTOFF_HZ = 20.0
#: First-order low-pass cutoffs checked for stability with each law, Hz.
CUTOFFS_HZ = (10.0, 20.0, 30.0, 50.0, 70.0, 100.0, 150.0)
#: The FIR the paper's section 5 suggests (31 taps, 20 Hz cutoff at 1 kHz), and two shorter.
FIR_TAPS, FIR_CUTOFF_HZ = 31, 20.0
FIRS = ((FIR_TAPS, FIR_CUTOFF_HZ), (11, 50.0), (7, 100.0))
#: The ki run with the 31-tap FIR in the loop to show it converges (below its bound of ~4).
FIR_STABLE_KI = 1.0

#: The prediction and the simulation agree within this (relative).
PREDICTION_RTOL = 0.02
#: "Too slow" / "obviously better": the other law's error larger by at least this factor.
CLEARLY = 2.0
#: Surface frequencies of the sweep (Hz). Each run lasts SWEEP_SETTLE_S (ten time constants
#: of the traditional law's slow mode, 1/η = 2 s) plus one period, the band taken over that
#: last period.
SWEEP_HZ = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
SWEEP_SETTLE_S = 20.0


def surface() -> iaac.Profile:
    """Fixed for 10 s, then the sinusoid (the curvature jump at 10 s)."""
    return iaac.Profile.piecewise(
        [
            (0.0, iaac.Profile.constant(0.0)),
            (JUMP_AT, iaac.Profile.sinusoid(0.0, AMPLITUDE, FREQUENCY_HZ)),
        ]
    )


def desired_force() -> iaac.Profile:
    """A quintic loading from 0 to 5 N over 0–10 s, then 5 N."""
    return iaac.Profile.quintic(0.0, JUMP_AT, 0.0, FORCE)


def iaac_law(ki: float = IAAC["ki"]) -> iaac.IntegralAdmittance:
    """The section 4 IAAC axis (another ki on request)."""
    return iaac.IntegralAdmittance(IAAC["m"], IAAC["b"], IAAC["k"], ki, DT)


def traditional_law(reading: Literal["literal", "continuous"]) -> iaac.AdaptiveVelocity:
    """The Fig. 8 velocity form, literal (5) or its continuous limit (7)."""
    return iaac.AdaptiveVelocity(
        TRADITIONAL["m"], TRADITIONAL["b"], TRADITIONAL["eta"], DT, reading=reading
    )


def _alpha(f: iaac.FirstOrderLowPass) -> float:
    return 1.0 - math.exp(-2.0 * math.pi * f.cutoff_hz / f.sample_rate_hz)


def loop_pole_radius(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    filt: iaac.FirFilter | iaac.FirstOrderLowPass | None,
) -> float:
    """Largest pole modulus of the sampled IAAC loop (one-sample delay) with ``filt`` in it.

    The traditional law in its continuous reading (7) is this loop with k = 0 and ki = η, but
    for its rectangular sum of the integral (a difference of order η T in the polynomial).
    """
    if filt is None:
        return analysis.discrete_filtered_pole_radius(m, b, k, ki, ke, dt)
    if isinstance(filt, iaac.FirstOrderLowPass):
        return analysis.discrete_filtered_pole_radius(
            m, b, k, ki, ke, dt, first_order_alpha=_alpha(filt)
        )
    return analysis.discrete_filtered_pole_radius(m, b, k, ki, ke, dt, taps=list(filt.taps))


def _filter_row(name: str, f: iaac.FirFilter | iaac.FirstOrderLowPass) -> dict[str, Any]:
    tk = dict(m=TRADITIONAL["m"], b=TRADITIONAL["b"], k=0.0, ki=TRADITIONAL["eta"])
    kw: dict[str, Any] = (
        {"first_order_alpha": _alpha(f)}
        if isinstance(f, iaac.FirstOrderLowPass)
        else {"taps": list(f.taps)}
    )
    row: dict[str, Any] = {
        "filter": name,
        "cutoff_hz": f.cutoff_hz,
        "iaac_pole_radius": loop_pole_radius(**IAAC, ke=KE, dt=DT, filt=f),
        "traditional_pole_radius": loop_pole_radius(**tk, ke=KE, dt=DT, filt=f),
        "ki_bound": analysis.discrete_filtered_ki_bound(
            IAAC["m"], IAAC["b"], IAAC["k"], KE, DT, **kw
        ),
    }
    if isinstance(f, iaac.FirFilter):
        row["group_delay_samples"] = f.group_delay_samples
        # the pure-delay model of the FIR (its low-frequency delay plus the measurement's)
        row["equivalent_delay"] = 1 + round(f.group_delay_samples)
        row["ki_bound_pure_delay"] = analysis.discrete_ki_bound(
            IAAC["m"], IAAC["b"], IAAC["k"], KE, DT, row["equivalent_delay"]
        )
    row["iaac_stable"] = row["iaac_pole_radius"] < 1.0
    row["traditional_stable"] = row["traditional_pole_radius"] < 1.0
    return row


def _filters() -> tuple[list[dict[str, Any]], iaac.FirstOrderLowPass]:
    """Stability of each candidate filter with each law; the lowest cutoff stable for both."""
    rows = [
        _filter_row(f"first-order low-pass {fc:g} Hz", iaac.FirstOrderLowPass(fc, 1.0 / DT))
        for fc in CUTOFFS_HZ
    ]
    rows += [
        _filter_row(f"FIR {taps} taps {fc:g} Hz", iaac.FirFilter(fc, 1.0 / DT, taps))
        for taps, fc in FIRS
    ]
    both = next(
        (
            r["cutoff_hz"]
            for r in rows[: len(CUTOFFS_HZ)]
            if r["iaac_stable"] and r["traditional_stable"]
        ),
        CUTOFFS_HZ[-1],
    )
    return rows, iaac.FirstOrderLowPass(both, 1.0 / DT)


def _settling(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """Time from the jump until |e| stays within ``band`` for the rest of [10, 20) s; NaN if
    never."""
    s = (t >= JUMP_AT) & (t < 2 * JUMP_AT)
    ts, es = t[s], np.abs(e[s])
    outside = np.nonzero(es > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == es.size - 1:
        return math.nan
    return float(ts[last + 1] - JUMP_AT)


def _band_of(t: np.ndarray, e: np.ndarray, a: float, b: float) -> float:
    s = (t >= a) & (t < b)
    return float(np.max(np.abs(e[s])))


def _phases(t: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    if not np.all(np.isfinite(e)):
        return {
            k: None
            for k in (
                "fixed_band",
                "recovery_peak",
                "recovery_settling_to_steady_band",
                "recovery_settling_to_paper_band",
                "sinusoid_band",
            )
        }
    steady = _band_of(t, e, 2 * JUMP_AT, DURATION)
    return {
        "fixed_band": number(_band_of(t, e, 0.0, JUMP_AT)),
        "recovery_peak": number(_band_of(t, e, JUMP_AT, 2 * JUMP_AT)),
        "recovery_settling_to_steady_band": number(_settling(t, e, 1.1 * steady)),
        "recovery_settling_to_paper_band": number(_settling(t, e, PAPER_BAND)),
        "sinusoid_band": number(steady),
    }


def offline_fir(r: iaac.SimResult) -> np.ndarray:
    """The recorded measured force filtered off-line by the 31-tap FIR, aligned by its group
    delay (exact for a linear-phase FIR): the estimate of the contact force at each sample (the
    last samples, with no future data, are NaN)."""
    fir = iaac.FirFilter(FIR_CUTOFF_HZ, 1.0 / DT, FIR_TAPS)
    x = np.zeros((r.t.size, 6))
    x[:, 2] = r.f_measured
    y = np.asarray(fir.filter(x))[:, 2]
    d = round(fir.group_delay_samples)
    return np.concatenate([y[d:], np.full(d, math.nan)])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(x * x)))


def _run_summary(r: iaac.SimResult) -> dict[str, Any]:
    out: dict[str, Any] = {
        "true": _phases(r.t, r.f - r.fd),
        "filtered": _phases(r.t, r.f_filtered - r.fd),
    }
    steady = r.t >= 2 * JUMP_AT
    out["finite"] = bool(np.all(np.isfinite(r.f)))
    out["contact_lost_fraction"] = float(np.mean(r.f <= 0.0))
    over = np.nonzero(~(np.abs(r.f - r.fd) < 10 * FORCE))[0]
    out["first_time_error_over_10x_force"] = number(r.t[over[0]]) if over.size else None
    out["peak_force"] = number(float(np.nanmax(np.abs(r.f))))
    # how far each signal the law could be given lies from the contact force itself, 20–30 s
    out["rms_measured_vs_contact"] = number(_rms((r.f_measured - r.f)[steady]))
    out["rms_filtered_vs_contact"] = number(_rms((r.f_filtered - r.f)[steady]))
    return out


def _frequency_sweep() -> list[dict[str, Any]]:
    """Steady error band per surface frequency, both laws, simulated and predicted."""
    rows = []
    laws: dict[
        str,
        tuple[Callable[[], iaac.IntegralAdmittance | iaac.AdaptiveVelocity], float, float, float],
    ] = {
        "iaac": (iaac_law, IAAC["m"], IAAC["b"], IAAC["ki"]),
        "traditional": (
            lambda: traditional_law("continuous"),
            TRADITIONAL["m"],
            TRADITIONAL["b"],
            TRADITIONAL["eta"],
        ),
    }
    for hz in SWEEP_HZ:
        row: dict[str, Any] = {"hz": hz}
        seconds = SWEEP_SETTLE_S + 1.0 / hz
        for name, (make, m, b, ki) in laws.items():
            r = iaac.simulate(
                make(),
                dt=DT,
                duration=seconds,
                ke=KE,
                contact="bilateral",
                surface=iaac.Profile.sinusoid(0.0, AMPLITUDE, hz),
                desired_force=FORCE,
                axis=2,
            )
            g = analysis.disturbance_tf(m, b, 0.0, ki, KE)
            row[name] = {
                "simulated": _band_of(r.t, r.f - r.fd, SWEEP_SETTLE_S, seconds),
                "predicted": AMPLITUDE * abs(complex(g(2j * math.pi * hz))),
            }
        rows.append(row)
    return rows


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 12


def _runs_spec(
    chosen: iaac.FirstOrderLowPass, both: iaac.FirstOrderLowPass, fir: iaac.FirFilter
) -> tuple[tuple[str, Any, float | None, Any], ...]:
    return (
        ("iaac_clean", iaac_law, None, None),
        ("iaac_noise_unfiltered", iaac_law, NOISE, None),
        ("iaac_noise_filtered", iaac_law, NOISE, chosen),
        ("iaac_noise_fir31", iaac_law, NOISE, fir),
        ("iaac_fir31_ki1", lambda: iaac_law(FIR_STABLE_KI), NOISE, fir),
        ("traditional_continuous_clean", lambda: traditional_law("continuous"), None, None),
        (
            "traditional_continuous_noise_filtered",
            lambda: traditional_law("continuous"),
            NOISE,
            chosen,
        ),
        (
            "traditional_continuous_noise_stable_filter",
            lambda: traditional_law("continuous"),
            NOISE,
            both,
        ),
        ("traditional_literal_clean", lambda: traditional_law("literal"), None, None),
    )


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Run the section 4 scenarios and the frequency sweep; draw Figs. 7–9 and two more."""
    advance("section 4: filter choice")
    filters, both = _filters()
    chosen = iaac.FirstOrderLowPass(CHOSEN_CUTOFF_HZ, 1.0 / DT)
    fir = iaac.FirFilter(FIR_CUTOFF_HZ, 1.0 / DT, FIR_TAPS)
    runs: dict[str, Any] = {}
    traces: dict[str, iaac.SimResult] = {}
    for key, make, noise, filt in _runs_spec(chosen, both, fir):
        advance(f"section 4: {runs_label(key, both.cutoff_hz)}")
        r = iaac.simulate(
            make(),
            dt=DT,
            duration=DURATION,
            ke=KE,
            surface=surface(),
            desired_force=desired_force(),
            noise=noise,
            seed=SEED,
            filter=filt,
            axis=2,
        )
        runs[key] = {"label": runs_label(key, both.cutoff_hz), **_run_summary(r)}
        traces[key] = r
    raw = traces["iaac_noise_unfiltered"]
    estimate = offline_fir(raw)
    steady = raw.t >= 2 * JUMP_AT
    offline = {
        "phases": _phases(raw.t[:-FIR_TAPS], (estimate - raw.fd)[:-FIR_TAPS]),
        "rms_estimate_vs_contact": number(_rms((estimate - raw.f)[steady])),
        "rms_measured_vs_contact": number(_rms((raw.f_measured - raw.f)[steady])),
    }
    advance("section 4: the surface's frequency, swept")
    sweep = _frequency_sweep()
    w = 2.0 * math.pi * FREQUENCY_HZ
    pred = {
        "iaac": AMPLITUDE
        * abs(
            complex(
                analysis.disturbance_tf(IAAC["m"], IAAC["b"], IAAC["k"], IAAC["ki"], KE)(1j * w)
            )
        ),
        "iaac_approx": AMPLITUDE * IAAC["b"] * w * w / IAAC["ki"],
        # the continuous-limit velocity form is IAAC with k = 0 and ki = η
        "traditional": AMPLITUDE
        * abs(
            complex(
                analysis.disturbance_tf(
                    TRADITIONAL["m"], TRADITIONAL["b"], 0.0, TRADITIONAL["eta"], KE
                )(1j * w)
            )
        ),
    }
    advance("section 4: figures")
    figs = [
        figure(
            out / "fig7.png",
            lambda axes: _draw_fig7(axes, traces),
            nrows=2,
            sharex=True,
            size=(9.0, 5.5),
        ),
        figure(
            out / "fig8.png",
            lambda axes: _draw_tracking(axes, traces, "traditional"),
            nrows=2,
            ncols=2,
            size=(13.0, 6.0),
        ),
        figure(
            out / "fig9.png",
            lambda axes: _draw_fig9(axes, traces, estimate),
            nrows=4,
            ncols=2,
            size=(13.0, 11.0),
        ),
        figure(
            out / "section4_unstable.png",
            lambda axes: _draw_unstable(axes, traces, both),
            nrows=3,
            sharex=True,
            size=(10.0, 9.0),
        ),
        figure(
            out / "section4_frequency.png",
            lambda axes: _draw_sweep(axes, sweep),
            ncols=2,
            size=(12.0, 4.2),
        ),
    ]
    return {
        "choices": {
            "dt": DT,
            "ke": KE,
            "contact": "unilateral",
            "surface_amplitude_m": AMPLITUDE,
            "surface_frequency_hz": FREQUENCY_HZ,
            "jump_at_s": JUMP_AT,
            "duration_s": DURATION,
            "force_n": FORCE,
            "force_profile": "quintic 0 → 5 N over 0–10 s, then constant",
            "noise_n": NOISE,
            "seed": SEED,
            "filter": f"first-order low-pass {chosen.cutoff_hz:g} Hz",
            "fir": f"FIR {FIR_TAPS} taps {FIR_CUTOFF_HZ:g} Hz",
            "lowest_cutoff_stable_for_both_hz": both.cutoff_hz,
        },
        "iaac": IAAC,
        "traditional": TRADITIONAL,
        "filters": filters,
        "runs": runs,
        "offline_fir": offline,
        "sweep": sweep,
        "sweep_settle_s": SWEEP_SETTLE_S,
        "fir_stable_ki": FIR_STABLE_KI,
        "prediction": pred,
        "paper_band": PAPER_BAND,
        "figures": figs,
    }


def runs_label(key: str, stable_cutoff_hz: float = 100.0) -> str:
    """Legend and table text of a run key."""
    return {
        "iaac_clean": "IAAC, no noise",
        "iaac_noise_unfiltered": "IAAC, ±0.2 N noise, no filter in the loop",
        "iaac_noise_filtered": f"IAAC, ±0.2 N noise, low-pass {CHOSEN_CUTOFF_HZ:g} Hz in the loop",
        "iaac_noise_fir31": f"IAAC, ±0.2 N noise, FIR {FIR_TAPS} taps in the loop",
        "iaac_fir31_ki1": f"IAAC with ki = {FIR_STABLE_KI:g}, ±0.2 N noise, FIR {FIR_TAPS} taps "
        "in the loop",
        "traditional_continuous_clean": "traditional (7), no noise",
        "traditional_continuous_noise_filtered": (
            f"traditional (7), ±0.2 N noise, low-pass {CHOSEN_CUTOFF_HZ:g} Hz"
        ),
        "traditional_continuous_noise_stable_filter": (
            f"traditional (7), ±0.2 N noise, low-pass {stable_cutoff_hz:g} Hz"
        ),
        "traditional_literal_clean": "traditional (5) literal, η = 0.5, no noise",
    }[key]


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------


def _shade(ax: Any) -> None:
    ax.axhspan(-PAPER_BAND, PAPER_BAND, color="grey", alpha=0.25, label="the paper's ±0.1 N")


def _draw_fig7(axes: Any, tr: dict[str, iaac.SimResult]) -> None:
    a = tr["iaac_clean"]
    axes[0, 0].plot(a.t, a.xe * 1e3, "k-", lw=1.2, label="surface xe (unknown to the law)")
    axes[0, 0].set_ylabel("surface position xe (mm)")
    axes[0, 0].set_title("(a) the environment: fixed, then ±10 mm at 0.1 Hz from 10 s", fontsize=10)
    axes[1, 0].plot(a.t, a.fd, "C3-", lw=1.2, label="desired force fd")
    axes[1, 0].set_ylabel("desired force fd (N)")
    axes[1, 0].set_title(
        "(b) the desired force: quintic loading to 5 N, then constant", fontsize=10
    )
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        legend_outside(ax)
    axes[1, 0].set_xlabel("time (s)")


#: The zoomed window of the tracking figures: the sinusoidal surface, after the recovery.
ZOOM = (2 * JUMP_AT, DURATION)


def _draw_rows(axes: Any, rows: list[tuple[str, str, list[tuple[Any, ...]], bool]]) -> None:
    """One row per quantity: the whole run on the left, 20–30 s on the right (the band the
    claims measure; the recovery peak at 10 s stays in full on the left)."""
    for i, (ylabel, title, traces, shade) in enumerate(rows):
        for col in (0, 1):
            ax = axes[i, col]
            if shade:
                _shade(ax)
            for t, y, style, label in traces:
                s = slice(None) if col == 0 else (t >= ZOOM[0]) & (t < ZOOM[1])
                ax.plot(t[s], y[s], lw=0.8, **style, label=label)
            ax.set_ylabel(ylabel)
            ax.set_title(f"({'abcd'[i]}) {title}" + ("" if col == 0 else ", 20–30 s"), fontsize=10)
            ax.grid(alpha=0.3)
        legend_outside(axes[i, 1])
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")


def _tracking_rows(r: iaac.SimResult) -> list[tuple[str, str, list[tuple[Any, ...]], bool]]:
    return [
        (
            "force (N)",
            "force tracking",
            [
                (r.t, r.fd, STYLES[1] | {"color": "C3"}, "desired force fd"),
                (r.t, r.f, STYLES[0], "contact force f"),
            ],
            False,
        ),
        (
            "force error f − fd (N)",
            "force tracking error",
            [(r.t, r.f - r.fd, STYLES[0], "f − fd")],
            True,
        ),
    ]


def _draw_tracking(axes: Any, tr: dict[str, iaac.SimResult], which: str) -> None:
    _draw_rows(axes, _tracking_rows(tr["traditional_continuous_clean"]))


def _draw_fig9(axes: Any, tr: dict[str, iaac.SimResult], estimate: np.ndarray) -> None:
    noisy, raw = tr["iaac_noise_filtered"], tr["iaac_noise_unfiltered"]
    _draw_rows(
        axes,
        [
            *_tracking_rows(tr["iaac_clean"]),
            (
                "force error (N)",
                f"±0.2 N noise, low-pass {CHOSEN_CUTOFF_HZ:g} Hz in the loop",
                [(noisy.t, noisy.f - noisy.fd, STYLES[0], "contact force − fd")],
                True,
            ),
            (
                "force error (N)",
                "±0.2 N noise, no filter in the loop, FIR off-line",
                [
                    (raw.t, estimate - raw.fd, STYLES[1], f"FIR {FIR_TAPS} taps on the data − fd"),
                    (raw.t, raw.f - raw.fd, STYLES[3] | {"color": "C7"}, "contact force − fd"),
                ],
                True,
            ),
        ],
    )


def _draw_unstable(axes: Any, tr: dict[str, iaac.SimResult], both: iaac.FirstOrderLowPass) -> None:
    groups = (
        (
            "(a) the traditional law (5) read literally, η = 0.5: diverges",
            ("traditional_literal_clean", "traditional_continuous_clean"),
        ),
        (
            f"(b) the {FIR_TAPS}-tap FIR in the loop: ki = 20 oscillates, ki = {FIR_STABLE_KI:g} "
            "converges",
            ("iaac_noise_fir31", "iaac_fir31_ki1"),
        ),
        (
            f"(c) the traditional (7) with a low-pass in the loop: {CHOSEN_CUTOFF_HZ:g} Hz "
            f"oscillates, {both.cutoff_hz:g} Hz does not",
            ("traditional_continuous_noise_filtered", "traditional_continuous_noise_stable_filter"),
        ),
    )
    for ax, (title, keys) in zip(axes.flat, groups, strict=True):
        for key, style in zip(keys, STYLES[2:], strict=False):
            r = tr[key]
            e = np.abs(r.f - r.fd)
            ax.semilogy(
                r.t,
                np.where(e > 0, e, np.nan),
                lw=0.7,
                **style,
                label=runs_label(key, both.cutoff_hz),
            )
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("|f − fd| (N)")
        ax.grid(alpha=0.3, which="both")
        legend_outside(ax)
    axes[-1, 0].set_xlabel("time (s)")


def _draw_sweep(axes: Any, sweep: list[dict[str, Any]]) -> None:
    hz = [s["hz"] for s in sweep]
    ax = axes[0, 0]
    for name, label, style in (
        ("iaac", "IAAC m 1, b 300, ki 20", STYLES[0]),
        ("traditional", "traditional (7) m 0.4, b 60, η 0.5", STYLES[1]),
    ):
        ax.loglog(
            hz,
            [s[name]["predicted"] for s in sweep],
            lw=1.2,
            **style,
            label=f"{label}: A |F/N(jω)|, (18)",
        )
        ax.loglog(
            hz,
            [s[name]["simulated"] for s in sweep],
            "o",
            color=style["color"],
            label=f"{label}: simulated",
        )
    ax.set_xlabel("surface frequency (Hz)")
    ax.set_ylabel("steady force error band (N)")
    ax.set_title("(a) ±10 mm sinusoidal surface, bilateral contact", fontsize=10)
    ax = axes[0, 1]
    ax.semilogx(
        hz,
        [s["traditional"]["predicted"] / s["iaac"]["predicted"] for s in sweep],
        "k-",
        label="(18)",
    )
    ax.semilogx(
        hz,
        [s["traditional"]["simulated"] / s["iaac"]["simulated"] for s in sweep],
        "o",
        color="C2",
        label="simulated",
    )
    ax.axhline(CLEARLY, color="grey", ls=":", label=f"{CLEARLY:g}× (“obviously better”)")
    ax.set_xlabel("surface frequency (Hz)")
    ax.set_ylabel("traditional error / IAAC error (1)")
    ax.set_title("(b) IAAC's advantage", fontsize=10)
    for ax in axes.flat:
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[0, 0])
    legend_outside(axes[0, 1])


# --------------------------------------------------------------------------------------------------
# Claims: pure functions of the measured results
# --------------------------------------------------------------------------------------------------

_BAND_QUOTE = (
    "“the robotic arm can still track the environment well, keeping the tracking force "
    "error at ±0.1N”"
)


def _band_claims(r: dict[str, Any]) -> list[Claim]:
    runs, pred = r["runs"], r["prediction"]
    clean = runs["iaac_clean"]["true"]["sinusoid_band"]
    noisy = runs["iaac_noise_filtered"]["true"]["sinusoid_band"]
    off = r["offline_fir"]["phases"]["sinusoid_band"]
    trad = runs["traditional_continuous_clean"]["true"]["sinusoid_band"]
    tol = f"max |error| over 20–30 s ≤ {PAPER_BAND:g} N"
    return [
        Claim(
            id="section4.band",
            section=6,
            ref="§4, Fig. 9",
            claim=_BAND_QUOTE,
            reading="the contact force's error on the ±10 mm surface with the ±0.2 N noise "
            f"and the low-pass filter in the loop (Fig. 6), {r['choices']['filter']}",
            measurement=f"{fmt(noisy, '.3f')} N (20–30 s); the surface alone costs "
            f"A |F/N(jω)| = {pred['iaac']:.4f} N",
            tolerance=tol,
            models={"the simulation": at_most(noisy, PAPER_BAND)},
            why="the ±0.2 N noise passes through the loop (its crossover ke/b ≈ 90 rad/s): "
            "the contact force follows part of it; the paper gives neither the "
            "sinusoid's frequency nor the filter",
        ),
        Claim(
            id="section4.band_offline",
            section=6,
            ref="§4–5, Fig. 9",
            claim=_BAND_QUOTE,
            reading=f"the filtered data's error: the FIR ({FIR_TAPS} taps, {FIR_CUTOFF_HZ:g} Hz) "
            "applied off-line to the recorded force (“to filter the data”), the loop "
            "running without a filter",
            measurement=f"{fmt(off, '.3f')} N (20–30 s) for the filtered data − fd; the "
            f"contact force's own error in that run "
            f"{fmt(runs['iaac_noise_unfiltered']['true']['sinusoid_band'], '.3f')} N",
            tolerance=tol,
            models={"the simulation": at_most(off, PAPER_BAND)},
            why="off-line the FIR costs the loop nothing and removes the sensor noise from what "
            "is plotted (the filtered data lie within 0.03 N RMS of the contact force), "
            "but the contact force itself follows the noise the loop passed below its "
            "crossover, which no low-pass after the fact removes",
        ),
        Claim(
            id="section4.band_clean",
            section=6,
            ref="§4, Fig. 9",
            claim=_BAND_QUOTE,
            reading="the loop's own error on the ±10 mm, 0.1 Hz surface, the noise off",
            measurement=f"{fmt(clean, '.4f')} N (20–30 s)",
            tolerance=tol,
            models={"the simulation": at_most(clean, PAPER_BAND)},
            why=f"A b ω²/ki = {pred['iaac_approx']:.4f} N at 0.1 Hz: it grows as ω², past "
            "0.1 N from about 0.13 Hz",
        ),
        Claim(
            id="section4.prediction",
            section=6,
            ref="(18)",
            claim="“F/N = ke s (m s² + k s + k) / (m s³ + b s² + (k + ke) s + ki ke)” (18)",
            reading="(18) with its numerator corrected to ke s (m s² + b s + k) (the derivation "
            "from (12) and (15) gives b, not k, in the middle) predicts the steady "
            "error on the sinusoidal surface, A |F/N(jω)|",
            measurement=f"IAAC simulated {fmt(clean, '.5f')} N, predicted {pred['iaac']:.5f} N; "
            f"traditional (7) simulated {fmt(trad, '.4f')} N, predicted "
            f"{pred['traditional']:.4f} N",
            tolerance=f"within {PREDICTION_RTOL:.0%}",
            models={
                "IAAC": within(clean, pred["iaac"], PREDICTION_RTOL),
                "the traditional law (7)": within(trad, pred["traditional"], PREDICTION_RTOL),
            },
            why="the one-sample delay changes the response by under 1 % at 0.1 Hz",
        ),
    ]


def _seconds_or_never(x: float | None) -> str:
    return "never" if x is None else f"{fmt(x, '.3g')} s"


def _dynamics_claims(r: dict[str, Any]) -> list[Claim]:
    runs = r["runs"]
    clean, tc = runs["iaac_clean"]["true"], runs["traditional_continuous_clean"]["true"]

    def faster(key: str) -> bool:
        a, b = clean[key], tc[key]
        return a is not None and (b is None or b > a)

    return [
        Claim(
            id="section4.no_steady_error",
            section=6,
            ref="abstract, §4",
            claim="“It has no steady-state error”; “In the fixed-point constant force tracking "
            "stage, the force curve can be perfectly tracked”",
            reading="at the fixed position (0–10 s, the quintic loading) the contact force "
            "follows fd with no lasting error",
            measurement=f"max |f − fd| over 0–10 s: {fmt(clean['fixed_band'], '.2e')} N",
            tolerance="≤ 1 mN",
            models={"the simulation": at_most(clean["fixed_band"], 1e-3)},
            why="F/Fd(0) = 1 and F/N(0) = 0 from the integral",
        ),
        Claim(
            id="section4.recovery",
            section=6,
            ref="§4, Figs. 8–9",
            claim="“Compared with the traditional adaptive admittance, through the integral "
            "adaptive admittance control, the mechanical arm converges faster after a "
            "sudden change in force”",
            reading="after the curvature jump at 10 s IAAC's error settles sooner than the "
            "traditional law's (continuous reading (7)): into ±0.1 N, and into 110 % of "
            "its own steady band",
            measurement=f"IAAC: peak {fmt(clean['recovery_peak'], '.3f')} N, into ±0.1 N after "
            f"{fmt(clean['recovery_settling_to_paper_band'], '.3g')} s, into its "
            f"band after {fmt(clean['recovery_settling_to_steady_band'], '.3g')} s; "
            f"traditional: peak {fmt(tc['recovery_peak'], '.3f')} N, into ±0.1 N "
            f"{_seconds_or_never(tc['recovery_settling_to_paper_band'])}, into its "
            f"band after {fmt(tc['recovery_settling_to_steady_band'], '.3g')} s",
            tolerance="strictly sooner (settling read to the 1 ms sample)",
            models={
                "into ±0.1 N": faster("recovery_settling_to_paper_band"),
                "into its own band": faster("recovery_settling_to_steady_band"),
            },
            why="the jump is a slope step v = Aω, met by the damper with ≈ b v; ki = 20 "
            "removes it within ~0.1 s, the traditional η = 0.5 is 40× slower",
        ),
        Claim(
            id="section4.traditional_slow",
            section=6,
            ref="§4, Fig. 8",
            claim="“It can be seen that the response is too slow to quickly track the changing "
            "environment”",
            reading="the traditional law (m 0.4, b 60, k 0, η 0.5, continuous reading (7); read "
            "literally it diverges: this report's section 4) leaves a clearly larger "
            "error on the sinusoidal surface than IAAC",
            measurement=f"steady band 20–30 s: traditional {fmt(tc['sinusoid_band'], '.3f')} N, "
            f"IAAC {fmt(clean['sinusoid_band'], '.3f')} N",
            tolerance=f"at least {CLEARLY:g}× IAAC's",
            models={
                "the simulation": tc["sinusoid_band"] is not None
                and clean["sinusoid_band"] is not None
                and tc["sinusoid_band"] >= CLEARLY * clean["sinusoid_band"]
            },
            why="η is an integral gain 40× below ki = 20: the surface error A b ω²/η is larger",
        ),
    ]


def _filter_claims(r: dict[str, Any]) -> list[Claim]:
    runs, off = r["runs"], r["offline_fir"]
    f = runs["iaac_noise_filtered"]
    unf, fil = runs["iaac_noise_unfiltered"]["true"], f["true"]
    fir = next(
        x for x in r["filters"] if x["filter"] == f"FIR {FIR_TAPS} taps {FIR_CUTOFF_HZ:g} Hz"
    )
    ki1 = runs["iaac_fir31_ki1"]["true"]["sinusoid_band"]
    quote = "“the noise-contaminated data is restored through a low-pass filter”"
    return [
        Claim(
            id="section4.filter_restores",
            section=6,
            ref="§4, Fig. 6",
            claim=quote,
            reading="the filtered signal is closer to the true contact force than the noisy "
            "measurement (RMS over 20–30 s), for the low-pass in the loop and for the "
            "FIR off-line",
            measurement=f"{r['choices']['filter']} in the loop: "
            f"{fmt(f['rms_filtered_vs_contact'], '.4f')} N against "
            f"{fmt(f['rms_measured_vs_contact'], '.4f')} N measured; FIR off-line: "
            f"{fmt(off['rms_estimate_vs_contact'], '.4f')} N against "
            f"{fmt(off['rms_measured_vs_contact'], '.4f')} N",
            tolerance="strictly smaller",
            models={
                "the low-pass in the loop": f["rms_filtered_vs_contact"]
                < f["rms_measured_vs_contact"],
                "the FIR off-line": off["rms_estimate_vs_contact"] < off["rms_measured_vs_contact"],
            },
            why="uniform ±0.2 N noise has an RMS of 0.115 N, spread up to 500 Hz; a first-order "
            "low-pass at 20 Hz keeps about 1/16 of its power (a quarter of its RMS), and "
            "the contact force itself moves slowly",
        ),
        Claim(
            id="section4.filter_improves",
            section=6,
            ref="§4, Fig. 6",
            claim=quote,
            reading="with the low-pass in the loop the contact force itself tracks better: its "
            "error on the sinusoidal surface is smaller than without a filter",
            measurement=f"contact-force error band 20–30 s: {fmt(unf['sinusoid_band'], '.3f')} N "
            f"without a filter, {fmt(fil['sinusoid_band'], '.3f')} N with "
            f"{r['choices']['filter']}; recovery peak "
            f"{fmt(unf['recovery_peak'], '.2f')} → "
            f"{fmt(fil['recovery_peak'], '.2f')} N",
            tolerance="strictly smaller",
            models={
                "the simulation": unf["sinusoid_band"] is not None
                and fil["sinusoid_band"] is not None
                and fil["sinusoid_band"] < unf["sinusoid_band"]
            },
            why="the loop already low-passes the noise above its crossover; the filter's lag "
            "costs damping, so the contact force follows the noise it leaves more, not "
            "less",
        ),
        Claim(
            id="section4.fir_in_loop",
            section=6,
            ref="§5, Figs. 10, 13",
            claim="“a finite impulse response FIR filter is used to filter high-frequency "
            "noise. The filters in the following text all use this filter”",
            reading=f"the FIR ({FIR_TAPS} taps, {FIR_CUTOFF_HZ:g} Hz) in the loop of the "
            "section 4 law (ki = 20) keeps it stable",
            measurement=f"with the FIR in the feedback the sampled loop is stable for ki < "
            f"{fir['ki_bound']:.3g} 1/s (pole radius "
            f"{fir['iaac_pole_radius']:.5f} at ki = 20); simulated error band "
            f"{fmt(runs['iaac_noise_fir31']['true']['sinusoid_band'], '.3g')} N at "
            f"ki = 20, {fmt(ki1, '.3g')} N at ki = {r['fir_stable_ki']:g}",
            tolerance="pole radius < 1; simulated error band below 1 N",
            models={
                "the filtered loop": fir["iaac_pole_radius"] < 1.0,
                "the simulation": at_most(runs["iaac_noise_fir31"]["true"]["sinusoid_band"], 1.0),
            },
            why=f"the FIR's phase lag near the loop's crossover destabilizes ki = 20; a pure "
            f"delay of {fir['equivalent_delay']} samples (its low-frequency group delay) "
            f"would allow no ki at all ({fir['ki_bound_pure_delay']:g}), far too "
            f"pessimistic: ki = {r['fir_stable_ki']:g} runs stable with it",
        ),
    ]


def _sweep_claims(r: dict[str, Any]) -> list[Claim]:
    sw = r["sweep"]
    quote = (
        "“when the environmental curvature is abrupt or the frequency of environmental "
        "position changes is high, the effect of integral adaptive admittance control is "
        "obviously better than that of traditional adaptive admittance control”"
    )
    ratios = {
        m: [s["traditional"][m] / s["iaac"][m] for s in sw] for m in ("predicted", "simulated")
    }
    names = {"predicted": "(18)", "simulated": "the simulation"}
    hz = ", ".join(f"{s['hz']:g}" for s in sw)
    return [
        Claim(
            id="section4.frequency_better",
            section=6,
            ref="§4",
            claim=quote,
            reading=f"IAAC's steady error on a ±10 mm sinusoidal surface is at most half the "
            f"traditional law's at every frequency swept ({hz} Hz)",
            measurement="traditional/IAAC error: "
            + "; ".join(f"{names[m]} " + ", ".join(f"{x:.2f}" for x in ratios[m]) for m in ratios),
            tolerance=f"ratio ≥ {CLEARLY:g} at every frequency",
            models={names[m]: all(x >= CLEARLY for x in ratios[m]) for m in ratios},
            why="where ω ≪ ki the error is A b ω²/ki: the ratio of b/ki, (60/0.5)/(300/20) = 8; "
            "where ki ≪ ω ≪ ke/b it is A b ω: the ratio of b, 60/300 = 0.2. The "
            "traditional law's ki = 0.5 1/s is passed first; from about 0.7 Hz its "
            "smaller damper gives it the smaller error",
        ),
        Claim(
            id="section4.frequency_grows",
            section=6,
            ref="§4",
            claim=quote,
            reading="IAAC's advantage grows with the surface's frequency (the higher the "
            "frequency, the larger the traditional/IAAC error ratio)",
            measurement="as in the row above",
            tolerance="the ratio rising at every step of the sweep (a step back under 1 % ignored)",
            models={
                names[m]: all(b >= a * 0.99 for a, b in zip(ratios[m], ratios[m][1:], strict=False))
                and ratios[m][-1] > ratios[m][0]
                for m in ratios
            },
            why="the advantage is largest at low frequency and shrinks as the frequency passes "
            "the traditional law's ki = 0.5 1/s (row above)",
        ),
    ]


def claims(r: dict[str, Any]) -> list[Claim]:
    """Every row of the section 4 part."""
    return _band_claims(r) + _dynamics_claims(r) + _filter_claims(r) + _sweep_claims(r)


def table(r: dict[str, Any]) -> str:
    """Markdown tables: filters, then the error bands per run and phase."""
    lines = [
        "| filter in the loop | IAAC pole radius (ki 20) | largest stable ki, exact filter "
        "(1/s) | largest stable ki, filter as a pure delay | traditional pole radius |",
        "|---|---|---|---|---|",
    ]
    for f in r["filters"]:
        pure = (
            "—"
            if "ki_bound_pure_delay" not in f
            else f"{f['ki_bound_pure_delay']:.4g} (delay {f['equivalent_delay']})"
        )
        lines.append(
            f"| {f['filter']} | {f['iaac_pole_radius']:.5f} | {f['ki_bound']:.4g} | "
            f"{pure} | {f['traditional_pole_radius']:.5f} |"
        )
    lines += [
        "",
        "| run | fixed 0–10 s (N) | recovery peak (N) | settle to own band (s) | "
        "settle to ±0.1 N (s) | sinusoid 20–30 s (N) | the law's filtered signal, "
        "20–30 s (N) |",
        "|---|---|---|---|---|---|---|",
    ]
    for run in r["runs"].values():
        t = run["true"]
        lines.append(
            f"| {run['label']} | {fmt(t['fixed_band'], '.3g')} | "
            f"{fmt(t['recovery_peak'], '.3g')} | "
            f"{fmt(t['recovery_settling_to_steady_band'], '.3g')} | "
            f"{fmt(t['recovery_settling_to_paper_band'], '.3g')} | "
            f"{fmt(t['sinusoid_band'], '.3g')} | "
            f"{fmt(run['filtered']['sinusoid_band'], '.3g')} |"
        )
    off = r["offline_fir"]["phases"]
    lines.append(
        f"| IAAC, ±0.2 N noise, no filter in the loop: FIR {FIR_TAPS} taps off-line on "
        f"the data | {fmt(off['fixed_band'], '.3g')} | {fmt(off['recovery_peak'], '.3g')} "
        f"| {fmt(off['recovery_settling_to_steady_band'], '.3g')} | "
        f"{fmt(off['recovery_settling_to_paper_band'], '.3g')} | "
        f"{fmt(off['sinusoid_band'], '.3g')} | — |"
    )
    lines += [
        "",
        "| surface (Hz) | IAAC simulated / (18) (N) | traditional simulated / (18) (N) "
        "| ratio simulated |",
        "|---|---|---|---|",
    ]
    for s in r["sweep"]:
        lines.append(
            f"| {s['hz']:g} | {s['iaac']['simulated']:.4g} / {s['iaac']['predicted']:.4g}"
            f" | {s['traditional']['simulated']:.4g} / "
            f"{s['traditional']['predicted']:.4g} | "
            f"{s['traditional']['simulated'] / s['iaac']['simulated']:.3g} |"
        )
    return "\n".join(lines)
