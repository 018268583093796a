"""The report writer of ``iaac reproduce``: report.md and results.json from the parts' results."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from iaac.tools.reproduce import accuracy, fig5, guard, section4, section5, stability
from iaac.tools.reproduce._common import PAPER, Claim, citation

#: Version of the results.json layout; bump it when a key changes meaning or disappears.
SCHEMA_VERSION = 2

#: Top-level keys of results.json (tests check them).
RESULT_KEYS = (
    "schema_version",
    "generator",
    "iaac_version",
    "paper",
    "quick",
    "elapsed_s",
    "claims",
    "fig5",
    "stability",
    "saturation",
    "section4",
    "section5",
    "accuracy",
    "guard",
    "figures",
)


def jsonable(x: Any) -> Any:
    """Recursively convert to JSON types: numpy scalars and arrays, tuples; NaN/inf → None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [jsonable(v) for v in x.tolist()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


def _row(cells: list[str]) -> str:
    """One Markdown table row, a ``|`` inside a cell escaped."""
    return "| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |"


def claims_table(claims: list[Claim]) -> str:
    """The claims table: one row per claim, its verdict in bold."""
    lines = [
        "| § | the paper | it says | read as | measured | tolerance | verdict | why |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(
            _row(
                [
                    f"{c.section} `{c.id}`",
                    c.ref,
                    c.claim,
                    c.reading,
                    c.measurement,
                    c.tolerance,
                    f"**{c.verdict()}**",
                    c.why,
                ]
            )
        )
    return "\n".join(lines)


def write(out: Path, results: dict[str, Any], claims: list[Claim]) -> None:
    """Write ``out/results.json`` and ``out/report.md``."""
    (out / "results.json").write_text(
        json.dumps(jsonable(results), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    (out / "report.md").write_text(markdown(results, claims), encoding="utf-8")


def _figure(name: str, caption: str) -> list[str]:
    return [f"![{name}]({name})", "", f"*{caption}*", ""]


def _choices(r: dict[str, Any]) -> list[str]:
    ch, s5 = r["section4"]["choices"], r["section5"]
    return [
        "## 2. Choices the paper leaves open",
        "",
        f"- Control period T = {ch['dt'] * 1e3:g} ms (1 kHz) everywhere but where a period is "
        "varied. The sampled loops have the one-sample measurement delay of a real loop (f(n) "
        "answers the command of n − 1) and ideal position tracking x = xr; section 7 runs the "
        "real-time engine against an emulated arm instead (its drives are neither rigid nor "
        "continuous).",
        "- Fig. 5: the paper gives no curve values; each parameter takes five values around the "
        "baseline (section 3). Its figure is read as drawn from (17), and every trend is tested "
        "in (17), in the sampled loop and in a simulation of it.",
        f"- Section 4 surface: fixed for {ch['jump_at_s']:g} s, then "
        f"{ch['surface_amplitude_m'] * 1e3:g} mm · sin(2π · {ch['surface_frequency_hz']:g} Hz · t)"
        f' ("±10 mm"); contact ke = {ch["ke"]:g} N/m, {ch["contact"]} (the surface cannot '
        f"pull). Force: {ch['force_profile']}. Noise uniform ±{ch['noise_n']:g} N on the "
        f"measured force (seed {ch['seed']}); filter in the loop: {ch['filter']} (the "
        f"{ch['fir']} allows ki up to about 4 only in the loop); the FIR off-line is the other "
        'reading of "to filter the data".',
        "- The traditional law of Fig. 8 is run in the continuous-limit reading (7) (an integral "
        "gain η); read literally (5) it diverges (this report's section 4).",
        f"- Section 5: ki = {s5['gains']['ki']:g} for both experiments (the paper gives ki only "
        f"for the curved surface); the FIR is the default configuration's "
        f"({s5['fir']['taps']} taps, {s5['fir']['cutoff_hz']:g} Hz, {s5['fir']['window']}), in "
        f"the loop and, in runs of their own, off-line; sensor noise ±{s5['noise_n']:g} N; the "
        f"paper's fd = −10 + 10 cos(0.4πt) is read in the task frame as 10 − 10 cos(0.4πt).",
        "",
    ]


def _fig5_section(f5: dict[str, Any]) -> list[str]:
    return [
        "## 3. Parameter study (Fig. 5), and the advice on k and ki",
        "",
        "Baseline m = 1 kg, b = 200 N s/m, k = 1000 N/m, ki = 5 1/s, ke = 27000 N/m; unit force "
        "step. Metrics read with their crossings interpolated between samples: rise time "
        "10–90 %, half time (to 50 %), overshoot, settling time (2 %); (17) on a 50 µs grid, "
        "exact from its residues; the sampled loop at 1 kHz with the one-sample delay; the "
        "simulation of that loop (which equals it to rounding).",
        "",
        *_figure(
            f5["figures"][0],
            "Reproduces the paper's Fig. 5 (a)–(e). Left: (17), as the "
            "paper's figure; right: the sampled loop at 1 kHz with the one-sample delay. "
            "What differs: the paper does not give its curves' values (these are chosen "
            "around the baseline), and the sampled loop, which the paper does not show, "
            "overshoots more.",
        ),
        fig5.table(f5),
        "",
        *_figure(
            f5["figures"][1],
            'The advice "k = 0 gives a better dynamic response" '
            "(section 3 of the paper; no figure of its own). (a) k = 0 rises fastest but "
            "settles slowest; (b) on a surface moving at constant speed only k = 0 leaves "
            "no steady force error (v k/ki from (18)).",
        ),
        *_figure(
            f5["figures"][2],
            'The advice "ki from 1 to 10" (no figure in the paper): '
            "IAE and settling time of the unit force step over ki, at the Fig. 5 gains and "
            "at those of sections 4–5; the grey band is 1 to 10.",
        ),
    ]


def _stability_section(st: dict[str, Any]) -> list[str]:
    return [
        "## 4. Stability",
        "",
        "The Routh bound (21) against the largest stable ki of the Tustin loop with the "
        "one-sample delay, over ke, at T = 1 ms and 0.25 ms. Where a curve stops, no ki > 0 is "
        "stable: the admittance itself cannot hold that contact with the delay.",
        "",
        *_figure(
            st["figures"][0],
            "The ki bounds (no figure in the paper): (21) and the sampled "
            "loop's, over the contact stiffness; the dotted line is the paper's "
            "ke = 27 kN/m.",
        ),
        "The traditional laws read literally (Ω updated once per sample, no T): the largest "
        "stable η of the loop closed through ke with the one-sample delay, for the admittance "
        "discretized by the Tustin section (as run here) and by semi-implicit Euler, Ω updated "
        "before or after its use in the sample — bisected on the loop's pole radius and, for "
        "Tustin, on simulated divergence of a 1 N step (a growing force error envelope over "
        f"{st['eta_criterion_seconds']:g} s).",
        "",
        *_figure(
            st["figures"][1],
            "The η bounds (3) and (6) (no figure in the paper): the "
            "stated bound T b/(T b + m) has no ke in it; the true limit falls with ke and "
            "depends on the discretization and the update order.",
        ),
        stability.table(st),
        "",
    ]


def _saturation_section(sa: dict[str, Any]) -> list[str]:
    return [
        "## 5. The saturation (10)",
        "",
        f"The sections 4–5 law (m 1, b 300, k 0, ki 5, the cascade realization), fd = "
        f"{sa['fd']:g} N from rest, a surface {sa['gap_m'] * 1e3:g} mm away (27 kN/m, "
        f"unilateral), 1 kHz, with uM = {sa['u_max']:g} N and without saturation. In free space "
        "the integral winds up on ef = −fd; (10) caps what the admittance sees, and with it the "
        "approach speed at uM/b.",
        "",
        *_figure(
            sa["figures"][0],
            "The saturation function of the paper's Fig. 3 and (10), "
            "exercised (no figure in the paper): (a) travel, (b) approach speed against "
            "uM/b, (c) contact force, (d) the admittance input u after (10).",
        ),
    ]


def _section4_section(s4: dict[str, Any]) -> list[str]:
    f = s4["figures"]
    return [
        "## 6. Simulation (the paper's section 4, Figs. 6–9)",
        "",
        "IAAC m = 1, b = 300, k = 0, ki = 20 against the traditional velocity form m = 0.4, "
        "b = 60, k = 0, η = 0.5. Force error e = f − fd of the true contact force, per phase: "
        "fixed position 0–10 s, recovery after the curvature jump 10–20 s (peak; settling: "
        "until |e| stays within 110 % of its steady band, and within ±0.1 N), sinusoidal "
        "surface 20–30 s (steady band).",
        "",
        *_figure(
            f[0],
            "Reproduces the paper's Fig. 7: (a) the environment, (b) the desired "
            "force. What differs: the paper gives neither the sinusoid's frequency nor the "
            "force level; 0.1 Hz and 5 N are chosen.",
        ),
        *_figure(
            f[1],
            "Reproduces the paper's Fig. 8: the traditional velocity form "
            "(m 0.4, b 60, k 0, η 0.5), no noise. What differs: η is read as the "
            "continuous limit (7), an integral gain of η; read literally (5) the law "
            "diverges (the figure of the loops that do not work, below). Right: 20–30 s.",
        ),
        *_figure(
            f[2],
            "Reproduces the paper's Fig. 9: IAAC (m 1, b 300, k 0, ki 20). (a)–(b) "
            "no noise; (c) ±0.2 N noise with the 20 Hz low-pass in the loop; (d) the same "
            "noise, no filter in the loop, the FIR applied off-line to the data. Right: "
            "20–30 s, where the ±0.1 N of the paper is measured. What differs: the paper "
            "shows one noisy run without saying where its filter acts; both readings are "
            "shown, and the noise-free loop.",
        ),
        *_figure(
            f[3],
            "The loops that do not work (no figure in the paper): the literal "
            "traditional law, the 31-tap FIR in the loop of ki = 20 (and ki = 1, which it "
            "allows), the traditional law with a 20 Hz low-pass in its loop.",
        ),
        *_figure(
            f[4],
            "The surface's frequency, swept (the paper's \"when the frequency of "
            'environmental position changes is high"; no figure in the paper): steady '
            "error of both laws on a ±10 mm sinusoid, bilateral contact.",
        ),
        "Filters in the loop, on the exact sampled loop with the filter's transfer function "
        "in its feedback (pole radius < 1 is stable), and the ki a pure-delay model of each FIR "
        "would allow:",
        "",
        section4.table(s4),
        "",
        f"Analytic steady band A·|F/N(jω)| (18, numerator corrected): IAAC "
        f"{s4['prediction']['iaac']:.5f} N (A b ω²/ki = {s4['prediction']['iaac_approx']:.5f} N), "
        f"traditional (7) {s4['prediction']['traditional']:.4f} N.",
        "",
    ]


def _section5_section(s5: dict[str, Any]) -> list[str]:
    fir, fx, cs, qu = s5["fir"], s5["fixed_point"], s5["curved_surface"], s5["position_quantum"]
    f = s5["figures"]
    return [
        "## 7. Experiments on the full stack (the paper's section 5, Figs. 10–13)",
        "",
        f"Every run takes the path of `iaac run` without its supervisor (heartbeats, "
        f"recording): {s5['stack']}, at {s5['rate_hz']:g} Hz. Gains m = {s5['gains']['m']:g}, "
        f"b = {s5['gains']['b']:g}, k = {s5['gains']['k']:g}, ki = {s5['gains']['ki']:g} "
        f"({s5['gains']['realization']}, u_max = {s5['gains']['u_max']:g} N).",
        "",
        f"- The FIR: {fir['taps']} taps, cutoff {fir['cutoff_hz']:g} Hz, {fir['window']} window "
        f"(stop band from {fir['stopband_edge_hz']:.0f} Hz, {fir['stopband_attenuation_db']:.0f} "
        f"dB), linear phase: {fir['group_delay_samples']:g} samples = "
        f"{fir['group_delay_ms']:g} ms of delay. In the loop it allows ki up to "
        f"{fir['ki_bound_filtered']:.3g} 1/s at ke = {s5['ke']:g} N/m (the exact loop with the "
        f"FIR in its feedback, which the configuration checks; read as "
        f"{fir['loop_delay_samples']} samples of pure delay it would allow "
        f"{fir['ki_bound_at_loop_delay']:.3g}): ki = {s5['gains']['ki']:g} is well inside. "
        "Off-line it is applied to the recorded force of runs without a filter in the loop.",
        "- Sign: the law's f is the task-frame force, positive in compression. The emulated "
        "sensor reads pressing as negative along its z (the flange points down), as the "
        f"paper's does; the configuration maps it to the task frame. The paper's "
        f"fd = {fx['setup']['fd_paper']} is a sensor-frame value, so the task-frame fd is "
        f"{fx['setup']['fd_task_frame']}: pressing from 0 to 20 N, period 5 s.",
        f"- Noise uniform ±{s5['noise_n']:g} N on each force channel (seed {s5['seed']}); each "
        "experiment also runs with the noise off, where the sensor reads the contact force "
        "itself (to 1 mN), and once more noise-free on drives with "
        f"{s5['fine_encoder']['counts_per_rev']:.0f}-count encoders "
        "(`bus.emulator.drives.encoder_counts_per_rev`), where the whole-count "
        "targets no longer show, to compare with the linear loop.",
        f"- Fixed point: {fx['setup']['surface']}, the default approach (5 mm/s, the law on at "
        f"1 N), then {fx['setup']['periods']} periods of fd holding xd. The first "
        f"{fx['setup']['transient_s']:g} s of the hold are the initial transient (contact at "
        "1 N meeting fd(0) = 0), left out of the band.",
        f"- Curved surface: the default task — approach, a quintic loading to "
        f"{cs['setup']['fd_n']:g} N in 1 s held 2 s, then {cs['setup']['move_mm']:.0f} mm along x "
        f"in {cs['setup']['move_s']:.0f} s (quintic time law) over {cs['setup']['surface']}, "
        "which the law does not know; then the engine's stop (fd to 0 in 0.5 s, a 10 mm "
        "retract).",
        f"- The emulated arm is neither rigid nor continuous: its drives yield under the contact "
        f"torque (the arm presents {s5['ke_effective']:.0f} N/m against the surface's "
        f"{s5['ke']:g} N/m, fitted from the noise-free fixed-point run) and take their targets "
        f"in whole encoder counts ({qu['counts_per_rev']:.0f} per revolution: "
        f"{qu['tip_step_um']:.2f} µm of tip height, {qu['force_n']:.3f} N of contact force per "
        "count of the joint with the longest lever).",
        "",
        section5.table(s5),
        "",
        *_figure(
            f[0],
            "Reproduces the paper's Fig. 10: (a) tracking force, (b) tracking force "
            "error. What differs: forces in the task frame (pressing > 0; the paper's "
            "sensor frame reads them negated), an emulated arm, and the noise-free run "
            "beside the noisy one.",
        ),
        *_figure(
            f[1],
            "Reproduces the paper's Fig. 12: the given desired position (a, b) and "
            "desired force (c) of the curved-surface experiment. What differs: the path "
            "is the default task's 100 mm straight line; the paper does not give its "
            "length or speed.",
        ),
        *_figure(
            f[2],
            "Reproduces the paper's Fig. 13: (a) tracking force, (b) tracking force "
            "error on the unknown surface. What differs: an emulated 5 mm dip rather than "
            "the 3D-printed surface, the task's phases and the stop marked.",
        ),
        *_figure(
            f[3],
            "The path over the surface during the move (no figure in the paper): the "
            "law corrects xd by ex to follow the dip it does not know.",
        ),
    ]


def _accuracy_section(acc: dict[str, Any]) -> list[str]:
    return [
        "## 8. Calculation accuracy of (14)",
        "",
        f"Discretization: the law (m 1, b 300, k 0, ki 20) driven by "
        f"{acc['discretization']['input']}, against its exact continuous response. Rounding: "
        f"drift max|ex − ref| / max|ref| against (14) evaluated in double-double, over "
        f"{acc['duration_s']:g} s at 1 kHz; open loop: white-noise force error ±1 N; closed "
        f"loop: spring ke = {acc['ke_closed_loop']:g} N/m, one-sample delay, fd = 5 N, ±1 N noise "
        "on the measured force, the reference running the same loop in double-double.",
        "",
        *_figure(
            acc["figures"][0],
            "The accuracy of (14) (no figure in the paper): (a) the "
            "discretization error against the period, Tustin against an Euler iteration; "
            "(b)–(c) float64 rounding drift of (14) verbatim and of the cascade.",
        ),
        accuracy.table(acc),
        "",
    ]


def _guard_section(g: dict[str, Any]) -> list[str]:
    gains = g["gains"]
    return [
        "## 9. An unknown stiffness: the gain guard (beyond the paper)",
        "",
        f"The paper's premise is an unknown surface, yet its bound (21) depends on ke. Configured "
        f"for {g['configured_ke']:g} N/m (m {gains['m']:g}, b {gains['b']:g}, k 0, ki "
        f"{gains['ki']:.1f} = {gains['ki_of_bound']:g} × the sampled bound there, no force "
        f"filter; the configuration's check accepts it), the default task runs on a "
        f"{g['surface_ke']:g} N/m surface ({g['encoder_counts_per_rev']} counts/rev encoders, "
        "±0.2 N noise, virtual clock), without and with the gain guard (the stiffness estimated "
        "online, the gains judged against its upper confidence bound by the sampled-loop "
        "analysis, an oscillation detector). The loading starts from the contact force in the "
        "first two "
        "rows; the third keeps the default task's loading from 0 N, whose lift-off after contact "
        "brings the tool back under the integral's windup onto the stiff surface, which no gain "
        "change prevents.",
        "",
        *_figure(
            g["figures"][0],
            "A surface ten times stiffer than configured: the force "
            "without and with the guard, the guard's ki, the estimate with ±3σ.",
        ),
        guard.table(g),
        "",
    ]


def markdown(r: dict[str, Any], claims: list[Claim]) -> str:
    """The whole report."""
    held = sum(c.holds for c in claims)
    parts = [
        "# Integral adaptive admittance control: the paper, reproduced",
        "",
        f"The paper: {citation()}.",
        "",
        f"Each claim of the paper is rerun with iaac {r['iaac_version']} "
        f"({'quick run' if r['quick'] else 'full run'}, {r['elapsed_s']:.0f} s). Equation, "
        "figure and section numbers are the paper's. Every claim is quoted, with how it is "
        "read; where two readings are defensible each has its row. A verdict is computed from "
        "every model the row names (the paper's continuous loop (17), the sampled loop, a "
        "simulation, the full stack) with the tolerance stated beside it: a claim that holds in "
        "one and not in another says so. Every number is measured by this run; results.json "
        f"holds them all. Of {len(claims)} rows, {held} hold and {len(claims) - held} do not.",
        "",
        "## 1. Claims",
        "",
        claims_table(claims),
        "",
        *_choices(r),
        *_fig5_section(r["fig5"]),
        *_stability_section(r["stability"]),
        *_saturation_section(r["saturation"]),
        *_section4_section(r["section4"]),
        *_section5_section(r["section5"]),
        *_accuracy_section(r["accuracy"]),
        *(_guard_section(r["guard"]) if "guard" in r else []),
    ]
    return "\n".join(parts)


__all__ = [
    "PAPER",
    "RESULT_KEYS",
    "SCHEMA_VERSION",
    "claims_table",
    "jsonable",
    "markdown",
    "write",
]
