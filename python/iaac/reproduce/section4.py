"""Item 5: the simulation of section 4 (Figs. 7–9) — IAAC against the traditional velocity form.

The choices the paper leaves open (DESIGN §2.9), stated here and in the report:

* control period T = 1 ms (1 kHz, the engine's cycle); contact stiffness ke = 27 000 N/m,
  unilateral (the surface cannot pull: the noisy runs lift off briefly while fd is still below
  the noise early in the loading, and the unstable runs bounce off; elsewhere a bilateral spring
  would give the same run), ideal position tracking with the one-sample delay;
* surface xe(t): fixed (0) for 10 s, then 10 mm · sin(2π · 0.1 Hz · t) — "±10 mm", with the
  curvature jump at 10 s (the slope jumps from 0 to A·ω = 6.3 mm/s there);
* desired force: a quintic from 0 to 5 N over 0–10 s, then constant 5 N;
* noise: uniform ±0.2 N added to the measured force (seed 1); the filter is chosen below.

Filter: a filter in the loop is a delay in the loop. The candidates are checked on the exact
sampled loop with the filter's own transfer function (pole radius of
``z Dh(z) Df(z) + ke Nh(z) Nf(z)``, ``H = Nh/Dh`` the Tustin admittance, ``Nf/Df`` the filter)
and, for the FIRs, with :func:`iaac.analysis.discrete_ki_bound` at the equivalent pure delay
(1 + group delay samples). The filter used is a first-order low-pass at 20 Hz (group delay
≈ 8 ms at low frequency): it leaves the IAAC loop's pole radius almost unchanged and cuts the
noise of the measured force; the 31-tap FIR (15 samples of delay) is run too, to show that it
destabilizes ki = 20. The traditional gains (b = 60, a lightly damped contact mode) are
destabilized by any first-order low-pass below about 100 Hz — they are run with the 20 Hz
filter (to show it) and with the lowest cutoff of ``CUTOFFS_HZ`` that keeps them stable.

Phases of the force error e = f − fd (true contact force): fixed position 0–10 s; recovery after
the jump 10–20 s (peak, and settling time: from 10 s until |e| stays within 110 % of the steady
sinusoidal band, and until it stays within the paper's ±0.1 N); sinusoidal surface 20–30 s
(steady band). The steady band is compared with the analytic ``A |F/N(jω)|`` (18, corrected),
≈ ``A b ω² / ki`` for k = 0, ω ≪ ki.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import iaac
from iaac import analysis
from iaac.reproduce._common import DT, Advance, Claim, figure, fmt, no_progress, number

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
#: The FIR the paper's section 5 suggests (31 taps, 20 Hz cutoff at 1 kHz).
FIR_TAPS, FIR_CUTOFF_HZ = 31, 20.0


def surface() -> iaac.Profile:
    """Fixed for 10 s, then the sinusoid (the curvature jump at 10 s)."""
    return iaac.Profile.piecewise([(0.0, iaac.Profile.constant(0.0)),
                                   (JUMP_AT, iaac.Profile.sinusoid(0.0, AMPLITUDE, FREQUENCY_HZ))])


def desired_force() -> iaac.Profile:
    """A quintic loading from 0 to 5 N over 0–10 s, then 5 N."""
    return iaac.Profile.quintic(0.0, JUMP_AT, 0.0, FORCE)


def iaac_law() -> iaac.IntegralAdmittance:
    """The section 4 IAAC axis."""
    return iaac.IntegralAdmittance(IAAC["m"], IAAC["b"], IAAC["k"], IAAC["ki"], DT)


def traditional_law(reading: str) -> iaac.AdaptiveVelocity:
    """The Fig. 8 velocity form, literal (5) or its continuous limit (7)."""
    return iaac.AdaptiveVelocity(TRADITIONAL["m"], TRADITIONAL["b"], TRADITIONAL["eta"], DT,
                                 reading=reading)


def loop_pole_radius(m: float, b: float, k: float, ki: float, ke: float, dt: float,
                     filt: iaac.FirFilter | iaac.FirstOrderLowPass | None) -> float:
    """Largest pole modulus of the sampled loop with the one-sample delay and ``filt`` in it.

    The filter's own transfer function enters the loop: a first-order low-pass
    ``y(n) = y(n−1) + α (x(n) − y(n−1))`` is ``α z / (z − (1 − α))``, an FIR ``Σ h_i z^−i``.
    """
    h = analysis.discrete_admittance_tf(m, b, k, ki, dt)
    nh = np.asarray(h.num[0][0], dtype=float)
    dh = np.asarray(h.den[0][0], dtype=float)
    if filt is None:
        nf, df = np.array([1.0]), np.array([1.0])
    elif isinstance(filt, iaac.FirstOrderLowPass):
        a = 1.0 - math.exp(-2.0 * math.pi * filt.cutoff_hz / filt.sample_rate_hz)
        nf, df = np.array([a, 0.0]), np.array([1.0, a - 1.0])
    else:
        nf = np.asarray(filt.taps, dtype=float)
        df = np.zeros(nf.size)
        df[0] = 1.0
    char = np.polyadd(np.polymul(np.polymul([1.0, 0.0], dh), df), ke * np.polymul(nh, nf))
    return float(np.max(np.abs(np.roots(char))))


def _filters() -> tuple[list[dict[str, Any]], iaac.FirstOrderLowPass]:
    """Stability of each candidate filter with each law; the lowest cutoff stable for both."""
    rows = []
    both = None
    tk = dict(m=TRADITIONAL["m"], b=TRADITIONAL["b"], k=0.0, ki=TRADITIONAL["eta"])
    for fc in CUTOFFS_HZ:
        f = iaac.FirstOrderLowPass(fc, 1.0 / DT)
        ri = loop_pole_radius(**IAAC, ke=KE, dt=DT, filt=f)
        rt = loop_pole_radius(**tk, ke=KE, dt=DT, filt=f)
        rows.append({"filter": f"first-order low-pass {fc:g} Hz", "cutoff_hz": fc,
                     "group_delay_samples": None,
                     "iaac_pole_radius": ri, "traditional_pole_radius": rt,
                     "iaac_stable": ri < 1.0, "traditional_stable": rt < 1.0})
        if both is None and ri < 1.0 and rt < 1.0:
            both = f
    for taps, fc in ((FIR_TAPS, FIR_CUTOFF_HZ), (11, 50.0), (7, 100.0)):
        f = iaac.FirFilter(fc, 1.0 / DT, taps)
        delay = 1 + round(f.group_delay_samples)
        rows.append({"filter": f"FIR {taps} taps {fc:g} Hz", "cutoff_hz": fc,
                     "group_delay_samples": f.group_delay_samples,
                     "iaac_pole_radius": loop_pole_radius(**IAAC, ke=KE, dt=DT, filt=f),
                     "traditional_pole_radius": loop_pole_radius(**tk, ke=KE, dt=DT, filt=f),
                     "ki_bound_at_equivalent_delay": analysis.discrete_ki_bound(
                         IAAC["m"], IAAC["b"], IAAC["k"], KE, DT, delay),
                     "equivalent_delay": delay})
        rows[-1]["iaac_stable"] = rows[-1]["iaac_pole_radius"] < 1.0
        rows[-1]["traditional_stable"] = rows[-1]["traditional_pole_radius"] < 1.0
    if both is None:  # every cutoff destabilizes one law: fall back to the fastest tried
        both = iaac.FirstOrderLowPass(CUTOFFS_HZ[-1], 1.0 / DT)
    return rows, both


def _settling(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """Time from the jump until |e| stays within ``band`` for the rest of [10, 20) s; NaN if never."""
    s = (t >= JUMP_AT) & (t < 2 * JUMP_AT)
    ts, es = t[s], np.abs(e[s])
    outside = np.nonzero(es > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == es.size - 1:
        return math.nan
    return float(ts[last + 1] - JUMP_AT)


def _phases(r: iaac.SimResult) -> dict[str, Any]:
    t = r.t
    out: dict[str, Any] = {}
    for name, e in (("true", r.f - r.fd), ("filtered", r.f_filtered - r.fd)):
        def peak(a: float, b: float, e: np.ndarray = e) -> float:
            s = (t >= a) & (t < b)
            return float(np.max(np.abs(e[s])))
        fin = bool(np.all(np.isfinite(e)))
        steady = peak(2 * JUMP_AT, DURATION) if fin else math.nan
        out[name] = {
            "fixed_band": number(peak(0.0, JUMP_AT)) if fin else None,
            "recovery_peak": number(peak(JUMP_AT, 2 * JUMP_AT)) if fin else None,
            "recovery_settling_to_steady_band": number(_settling(t, e, 1.1 * steady)) if fin else None,
            "recovery_settling_to_paper_band": number(_settling(t, e, PAPER_BAND)) if fin else None,
            "sinusoid_band": number(steady),
        }
    out["finite"] = bool(np.all(np.isfinite(r.f)))
    out["contact_lost_fraction"] = float(np.mean(r.f <= 0.0))
    e = r.f - r.fd
    over = np.nonzero(~(np.abs(e) < 10 * FORCE))[0]
    out["first_time_error_over_10x_force"] = number(r.t[over[0]]) if over.size else None
    out["peak_force"] = number(float(np.nanmax(np.abs(r.f))))
    return out


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 10


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Run the section 4 scenarios; draw ``section4.png``."""
    advance("section 4: filter choice")
    filters, both = _filters()
    chosen = iaac.FirstOrderLowPass(CHOSEN_CUTOFF_HZ, 1.0 / DT)
    fir = iaac.FirFilter(FIR_CUTOFF_HZ, 1.0 / DT, FIR_TAPS)
    runs_spec = (
        ("iaac_clean", "IAAC, no noise", iaac_law, None, None),
        ("iaac_noise_unfiltered", "IAAC, ±0.2 N noise, no filter", iaac_law, NOISE, None),
        ("iaac_noise_filtered", f"IAAC, ±0.2 N noise, low-pass {chosen.cutoff_hz:g} Hz",
         iaac_law, NOISE, chosen),
        ("iaac_noise_fir31", "IAAC, ±0.2 N noise, FIR 31 taps 20 Hz", iaac_law, NOISE, fir),
        ("traditional_continuous_clean", "traditional (7) continuous, no noise",
         lambda: traditional_law("continuous"), None, None),
        ("traditional_continuous_noise_filtered",
         f"traditional (7) continuous, ±0.2 N noise, low-pass {chosen.cutoff_hz:g} Hz",
         lambda: traditional_law("continuous"), NOISE, chosen),
        ("traditional_continuous_noise_stable_filter",
         f"traditional (7) continuous, ±0.2 N noise, low-pass {both.cutoff_hz:g} Hz",
         lambda: traditional_law("continuous"), NOISE, both),
        ("traditional_literal_clean", "traditional (5) literal, no noise",
         lambda: traditional_law("literal"), None, None),
    )
    runs: dict[str, Any] = {}
    traces: dict[str, iaac.SimResult] = {}
    for key, label, make, noise, filt in runs_spec:
        advance(f"section 4: {label}")
        r = iaac.simulate(make(), dt=DT, duration=DURATION, ke=KE, surface=surface(),
                          desired_force=desired_force(), noise=noise, seed=SEED, filter=filt,
                          axis=2)
        runs[key] = {"label": label, **_phases(r)}
        traces[key] = r
    w = 2.0 * math.pi * FREQUENCY_HZ
    pred = {
        "iaac": AMPLITUDE * abs(complex(analysis.disturbance_tf(
            IAAC["m"], IAAC["b"], IAAC["k"], IAAC["ki"], KE)(1j * w))),
        "iaac_approx": AMPLITUDE * IAAC["b"] * w * w / IAAC["ki"],
        # The continuous-limit velocity form is IAAC with k = 0 and ki = η (DESIGN §2.5).
        "traditional": AMPLITUDE * abs(complex(analysis.disturbance_tf(
            TRADITIONAL["m"], TRADITIONAL["b"], 0.0, TRADITIONAL["eta"], KE)(1j * w))),
    }
    advance("section 4: figure")
    fig = figure(out / "section4.png", lambda axes: _draw(axes, traces), nrows=2, ncols=2,
                 size=(13.0, 8.0))
    return {
        "choices": {"dt": DT, "ke": KE, "contact": "unilateral", "surface_amplitude_m": AMPLITUDE,
                    "surface_frequency_hz": FREQUENCY_HZ, "jump_at_s": JUMP_AT,
                    "duration_s": DURATION, "force_n": FORCE,
                    "force_profile": "quintic 0 → 5 N over 0–10 s, then constant",
                    "noise_n": NOISE, "seed": SEED,
                    "filter": f"first-order low-pass {chosen.cutoff_hz:g} Hz",
                    "lowest_cutoff_stable_for_both_hz": both.cutoff_hz},
        "iaac": IAAC, "traditional": TRADITIONAL, "filters": filters, "runs": runs,
        "prediction": pred, "paper_band": PAPER_BAND, "figure": fig,
    }


def _draw(axes: Any, tr: dict[str, iaac.SimResult]) -> None:
    a = tr["iaac_clean"]
    ax = axes[0, 0]
    ax.plot(a.t, a.xe * 1e3, "k-", lw=1, label="surface xe (mm)")
    ax.plot(a.t, a.fd, "C3-", lw=1, label="desired force fd (N)")
    ax.plot(a.t, a.f, "C0--", lw=1, label="IAAC contact force (N)")
    ax.set_title("(a) scenario (Fig. 7) and IAAC force")
    ax.legend(fontsize=8)
    for ax, keys, title in (
            (axes[0, 1], ("traditional_continuous_clean", "iaac_clean"),
             "(b) force error f − fd, no noise (Figs. 8–9)"),
            (axes[1, 0], ("traditional_continuous_noise_stable_filter", "iaac_noise_filtered"),
             "(c) f − fd with ±0.2 N noise, stable filters")):
        for key in keys:
            r = tr[key]
            ax.plot(r.t, r.f - r.fd, lw=0.7, label=runs_label(key))
        ax.axhspan(-PAPER_BAND, PAPER_BAND, color="grey", alpha=0.3, label="paper ±0.1 N")
        ax.set_ylim(-2.0, 2.0)
        ax.set_title(title)
        ax.legend(fontsize=7)
    ax = axes[1, 1]
    for key, color in (("traditional_literal_clean", "C3"), ("iaac_noise_fir31", "C2"),
                       ("traditional_continuous_noise_filtered", "C1")):
        r = tr[key]
        e = np.abs(r.f - r.fd)
        ax.semilogy(r.t, np.where(e > 0, e, np.nan), color=color, lw=0.6, label=runs_label(key))
    ax.set_title("(d) unstable loops: |f − fd| (N)")
    ax.legend(fontsize=7)
    for ax in axes.flat:
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)


def runs_label(key: str) -> str:
    """Legend text of a run key."""
    return {
        "iaac_clean": "IAAC",
        "iaac_noise_unfiltered": "IAAC, noise, no filter",
        "iaac_noise_filtered": f"IAAC, noise, low-pass {CHOSEN_CUTOFF_HZ:g} Hz",
        "iaac_noise_fir31": "IAAC, noise, FIR 31 taps",
        "traditional_continuous_clean": "traditional (7)",
        "traditional_continuous_noise_filtered":
            f"traditional (7), noise, low-pass {CHOSEN_CUTOFF_HZ:g} Hz",
        "traditional_continuous_noise_stable_filter": "traditional (7), noise, low-pass (stable)",
        "traditional_literal_clean": "traditional (5) literal, η = 0.5",
    }[key]


def claims(r: dict[str, Any]) -> list[Claim]:
    """Rows: the ±0.1 N claim (clean and noisy), the prediction, recovery, 'too slow'."""
    runs, pred = r["runs"], r["prediction"]
    clean = runs["iaac_clean"]["true"]
    noisy = runs["iaac_noise_filtered"]["true"]
    tc = runs["traditional_continuous_clean"]["true"]
    lit = runs["traditional_literal_clean"]
    return [
        Claim(id="section4.band", item=5,
              claim="IAAC (m 1, b 300, k 0, ki 20) keeps the force error within ±0.1 N on the "
                    "±10 mm curved surface, with ±0.2 N noise and a low-pass filter",
              measurement=(f"steady band 20–30 s: {noisy['sinusoid_band']:.3f} N with noise and "
                           f"{r['choices']['filter']} (true force); {clean['sinusoid_band']:.4f} N "
                           f"without noise"),
              holds=bool(noisy["sinusoid_band"] <= PAPER_BAND),
              why=(f"the surface alone costs A·|F/N(jω)| = {pred['iaac']:.4f} N at 0.1 Hz, inside "
                   f"±0.1 N; the ±0.2 N noise passing through the loop adds the rest. The paper "
                   f"gives neither the sinusoid's frequency nor the filter (DESIGN §2.9); at a "
                   f"higher frequency the band grows as ω²")),
        Claim(id="section4.filter", item=5,
              claim="the ±0.2 N noise in the fed-back force is restored by a low-pass filter",
              measurement=(f"{r['choices']['filter']}: measured-signal band 20–30 s "
                           f"{runs['iaac_noise_unfiltered']['filtered']['sinusoid_band']:.3f} → "
                           f"{runs['iaac_noise_filtered']['filtered']['sinusoid_band']:.3f} N, "
                           f"true-force band {runs['iaac_noise_unfiltered']['true']['sinusoid_band']:.3f}"
                           f" → {noisy['sinusoid_band']:.3f} N; a 31-tap FIR destabilizes the "
                           f"loop (band {runs['iaac_noise_fir31']['true']['sinusoid_band']:.3g} N); "
                           f"the traditional gains need a cutoff ≥ "
                           f"{r['choices']['lowest_cutoff_stable_for_both_hz']:g} Hz"),
              holds=bool(runs["iaac_noise_filtered"]["filtered"]["sinusoid_band"]
                         < runs["iaac_noise_unfiltered"]["filtered"]["sinusoid_band"]
                         and math.isfinite(noisy["sinusoid_band"])),
              why=("a filter in the loop is a delay in the loop: the FIR's 15 samples leave no "
                   "stable ki at all (discrete_ki_bound(delay=16) = 0); the loop itself already "
                   f"low-passes the noise above its crossover ke/b ≈ {KE / IAAC['b']:.0f} rad/s, so "
                   "the filter cleans the signal, not the contact force")),
        Claim(id="section4.prediction", item=5,
              claim="(derived, DESIGN §1) the curved-surface error is A|F/N(jω)| ≈ A b ω²/ki",
              measurement=(f"simulated {clean['sinusoid_band']:.5f} N, predicted "
                           f"{pred['iaac']:.5f} N (A b ω²/ki = {pred['iaac_approx']:.5f}); "
                           f"traditional {tc['sinusoid_band']:.4f} vs {pred['traditional']:.4f} N"),
              holds=bool(abs(clean["sinusoid_band"] - pred["iaac"]) < 0.02 * pred["iaac"]),
              why="F/N (18) with the typo corrected; the one-sample delay changes it by < 1 %"),
        Claim(id="section4.no_steady_error", item=5,
              claim="IAAC has no steady-state force error (fixed position, constant force)",
              measurement=(f"fixed-position band 0–10 s during the quintic loading: "
                           f"{clean['fixed_band']:.2e} N; Fig. 5 steps settle to 1 within "
                           f"rounding"),
              holds=bool(clean["fixed_band"] < 1e-3),
              why="F/Fd(0) = 1 and F/N(0) = 0 from the integral; a ramp disturbance is rejected "
                  "too for k = 0"),
        Claim(id="section4.recovery", item=5,
              claim="after the curvature jump IAAC converges faster than the traditional law",
              measurement=(f"IAAC: peak {clean['recovery_peak']:.3f} N, within 110 % of its "
                           f"steady band after {fmt(clean['recovery_settling_to_steady_band'], '.3g')}"
                           f" s, within ±0.1 N after {fmt(clean['recovery_settling_to_paper_band'], '.3g')}"
                           f" s; traditional (continuous): peak {tc['recovery_peak']:.3f} N, "
                           f"{fmt(tc['recovery_settling_to_steady_band'], '.3g')} s to its band, "
                           f"±0.1 N {'never' if tc['recovery_settling_to_paper_band'] is None else fmt(tc['recovery_settling_to_paper_band'], '.3g') + ' s'}"),
              holds=bool(clean["recovery_settling_to_paper_band"] is not None and (
                  tc["recovery_settling_to_paper_band"] is None
                  or tc["recovery_settling_to_paper_band"] > clean["recovery_settling_to_paper_band"])),
              why=("the jump is a slope step v = Aω: the damper answers with ≈ b·v "
                   f"({IAAC['b'] * AMPLITUDE * 2 * math.pi * FREQUENCY_HZ:.2f} N for b = 300, a "
                   "higher peak than the traditional b = 60), then ki = 20 removes it within "
                   "~0.1 s; the traditional integral gain η = 0.5 is 40× slower")),
        Claim(id="section4.traditional_slow", item=5,
              claim="the traditional velocity form (m 0.4, b 60, k 0, η 0.5) is too slow to "
                    "track the changing environment (Fig. 8)",
              measurement=(f"continuous-limit reading: steady band {tc['sinusoid_band']:.3f} N vs "
                           f"IAAC {clean['sinusoid_band']:.3f} N; literal reading: diverges "
                           f"(|f − fd| > 50 N at "
                           f"{fmt(lit['first_time_error_over_10x_force'], '.3g')} s, peak "
                           f"{fmt(lit['peak_force'], '.3g')} N, contact lost "
                           f"{100 * lit['contact_lost_fraction']:.0f} % of the time)"),
              holds=bool(tc["sinusoid_band"] > 2 * clean["sinusoid_band"]),
              why="in the continuous reading (7) η is an integral gain: 40× below ki = 20, so the "
                  "surface error A b ω²/η is larger; the literal (5) is an integral gain η/T = 500 "
                  "1/s, far outside the stable range (item 4)"),
    ]


def table(r: dict[str, Any]) -> str:
    """Markdown tables: filters, then the error bands per run and phase."""
    lines = ["| filter | IAAC pole radius | traditional pole radius | ki bound at equivalent delay |",
             "|---|---|---|---|"]
    for f in r["filters"]:
        kb = f.get("ki_bound_at_equivalent_delay")
        kb_s = "—" if kb is None else f"{kb:.4g} (delay {f['equivalent_delay']})"
        lines.append(f"| {f['filter']} | {f['iaac_pole_radius']:.5f} | "
                     f"{f['traditional_pole_radius']:.5f} | {kb_s} |")
    lines += ["", "| run | fixed 0–10 s (N) | recovery peak (N) | settle to steady band (s) | "
              "settle to ±0.1 N (s) | sinusoid 20–30 s (N) | filtered-signal sinusoid band (N) |",
              "|---|---|---|---|---|---|---|"]
    for run in r["runs"].values():
        t = run["true"]
        lines.append(f"| {run['label']} | {fmt(t['fixed_band'], '.3g')} | "
                     f"{fmt(t['recovery_peak'], '.3g')} | "
                     f"{fmt(t['recovery_settling_to_steady_band'], '.3g')} | "
                     f"{fmt(t['recovery_settling_to_paper_band'], '.3g')} | "
                     f"{fmt(t['sinusoid_band'], '.3g')} | "
                     f"{fmt(run['filtered']['sinusoid_band'], '.3g')} |")
    return "\n".join(lines)
