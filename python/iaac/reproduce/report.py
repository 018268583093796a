"""The report writer of ``iaac reproduce``: report.md and results.json from the parts' results."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from iaac.reproduce import accuracy, fig5, section4, section5, stability
from iaac.reproduce._common import Claim

#: Version of the results.json layout; bump it when a key changes meaning or disappears.
SCHEMA_VERSION = 1

#: Top-level keys of results.json (tests check them).
RESULT_KEYS = ("schema_version", "generator", "iaac_version", "quick", "elapsed_s", "claims",
               "fig5", "stability", "section4", "section5", "accuracy", "figures")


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


def _verdict(holds: bool | None) -> str:
    return {True: "**holds**", False: "**does not hold**", None: "not a yes/no"}[holds]


def _row(cells: list[str]) -> str:
    """One Markdown table row, a ``|`` inside a cell escaped."""
    return "| " + " | ".join(x.replace("|", "\\|") for x in cells) + " |"


def _claims_table(claims: list[Claim]) -> str:
    lines = ["| # | paper claim | our measurement | holds | why |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(_row([str(c.item), c.claim, c.measurement, _verdict(c.holds), c.why]))
    return "\n".join(lines)


#: Issue 5's numbered must-haves: (item, what it asks, where the report answers it).
MUST_HAVES = (
    (1, "`iaac reproduce [--out DIR] [--quick]` writes report.md, PNG figures and results.json; "
        "the full run within 5 minutes, with a progress bar", "this directory"),
    (2, "the claims table at the top: paper claim | our measurement | holds | why",
        "the table above"),
    (3, "Fig. 5 (a–e): step responses varying m, b, k, ki, ke over ≥ 4 values; rise, overshoot, "
        "settling (step_info); a verdict per stated trend", "rows 3, section 3"),
    (4, "stability: Routh (21) against the delayed discrete loop over ke at 1 ms and 0.25 ms; "
        "the η bound (3)/(6) by simulation", "rows 4, section 4"),
    (5, "section 4: IAAC against the traditional velocity form, continuous and literal "
        "readings, with and without noise and filter; bands per phase against ±0.1 N and "
        "|F/N(jω)|", "rows 5, section 5"),
    (6, "section 5 on the full stack: fixed-point tracking with the FIR (±0.8 N), the unknown "
        "curved surface at 5 N, ki = 5 (±0.8 N); figures as Figs. 10 and 13",
     "rows 6, section 6"),
    (7, "the accuracy of (14): drift of the direct form and the cascade against "
        "extended precision, an hour at 1 kHz, k = 0, open and closed loop",
     "rows 7, section 7"),
    (8, "tests: the results.json schema and the claims that must hold, on a --quick run",
     "tests/python/test_reproduce.py"),
)


def _coverage_table(r: dict[str, Any], claims: list[Claim]) -> str:
    """Each must-have of issue 5, where it is answered, and what this run measured for it."""
    def rows(item: int) -> str:
        mine = [c for c in claims if c.item == item]
        return (f"{len(mine)} rows: {sum(c.holds is True for c in mine)} hold, "
                f"{sum(c.holds is False for c in mine)} do not")

    s5 = r["section5"]
    verdicts = all(c.measurement and isinstance(c.holds, bool) for c in claims)
    measured = {
        1: f"{r['elapsed_s']:.0f} s ({'quick' if r['quick'] else 'full'} run), "
           f"{len(r['figures'])} PNG figures",
        2: f"{len(claims)} rows, {'every one' if verdicts else 'not every one'} with a "
           f"measured verdict",
        3: f"{rows(3)}; {sum(len(v) for v in r['fig5']['cases'].values())} step responses",
        4: f"{rows(4)}; "
           f"{sum(len(c['discrete']) for c in r['stability']['curves'])} discrete bound curves "
           f"over ke",
        5: f"{rows(5)}; {len(r['section4']['runs'])} simulated runs",
        6: f"{rows(6)}; fixed point {s5['fixed_point']['setup']['periods']} periods, move "
           f"{s5['curved_surface']['setup']['move_mm']:.0f} mm, 6 engine runs",
        7: f"{rows(7)}; {r['accuracy']['duration_s']:g} s at 1 kHz",
        8: "the suite runs this command with --quick and asserts the schema and the claims",
    }
    lines = ["| # | must-have | answered by | this run |", "|---|---|---|---|"]
    for item, what, where in MUST_HAVES:
        lines.append(_row([str(item), what, where, measured[item]]))
    return "\n".join(lines)


def write(out: Path, results: dict[str, Any], claims: list[Claim]) -> None:
    """Write ``out/results.json`` and ``out/report.md``."""
    (out / "results.json").write_text(
        json.dumps(jsonable(results), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    (out / "report.md").write_text(_markdown(results, claims), encoding="utf-8")


def _markdown(r: dict[str, Any], claims: list[Claim]) -> str:
    f5, st, s4, s5, acc = (r["fig5"], r["stability"], r["section4"], r["section5"],
                           r["accuracy"])
    ch = s4["choices"]
    held = sum(c.holds is True for c in claims)
    failed = sum(c.holds is False for c in claims)
    parts = [
        "# The paper, reproduced with iaac",
        "",
        f"Integral adaptive admittance control (IAAC), rerun claim by claim with iaac "
        f"{r['iaac_version']} ({'quick run' if r['quick'] else 'full run'}, "
        f"{r['elapsed_s']:.0f} s). Equation numbers are the paper's; DESIGN.md §1–2 hold the "
        f"checked math and the traps. Every number below is measured by this run; "
        f"results.json holds them all. {held} claims hold, {failed} do not.",
        "",
        "## Claims",
        "",
        _claims_table(claims),
        "",
        "## The issue's must-haves, and where this report answers them",
        "",
        _coverage_table(r, claims),
        "",
        "## Choices the paper leaves open (DESIGN §2.9)",
        "",
        f"- Control period T = {ch['dt'] * 1e3:g} ms (1 kHz) everywhere. The simulations "
        f"(items 3–5, 7) have the one-sample measurement delay of a real loop (f(n) answers the "
        f"command of n−1) and ideal position tracking x = xr; section 5 runs the engine against "
        f"the emulated arm instead (its drives are neither rigid nor continuous).",
        f"- Section 4 surface: fixed for {ch['jump_at_s']:g} s, then "
        f"{ch['surface_amplitude_m'] * 1e3:g} mm · sin(2π · {ch['surface_frequency_hz']:g} Hz · t)"
        f" (\"±10 mm\"); contact ke = {ch['ke']:g} N/m, {ch['contact']} (the surface cannot "
        f"pull: noisy runs lift off briefly early in the loading, unstable runs bounce off).",
        f"- Force: {ch['force_profile']} ({ch['force_n']:g} N).",
        f"- Noise uniform ±{ch['noise_n']:g} N on the measured force (seed {ch['seed']}); filter: "
        f"{ch['filter']} (see section 4 for why; a 31-tap FIR at 1 kHz destabilizes ki = 20).",
        "- The traditional law of Fig. 8 is run in the continuous-limit reading (7) (Ω̇ = η ef, "
        "an integral gain η); read literally (5) it diverges, shown alongside.",
        "- Fig. 5 sweeps: the paper gives no curve values; each parameter takes five values "
        "around the baseline (table below).",
        f"- Section 5: ki = {s5['gains']['ki']:g} for both experiments (the paper gives ki only "
        f"for the curved surface); the FIR is the default configuration's "
        f"({s5['fir']['taps']} taps, {s5['fir']['cutoff_hz']:g} Hz, {s5['fir']['window']}); "
        f"sensor noise ±{s5['noise_n']:g} N; the paper's fd = −10 + 10 cos(0.4πt) is read in "
        f"the task frame as 10 − 10 cos(0.4πt) (section 6 below).",
        "",
        "## 3. Parameter study (Fig. 5)",
        "",
        f"Baseline m = 1, b = 200, k = 1000, ki = 5, ke = 27000 N/m; unit force step. Solid: the "
        f"simulated loop (iaac.simulate, bilateral spring, T = 1 ms, one-sample delay); dashed: "
        f"the continuous F/Fd (17). Metrics from python-control's step_info (rise 10–90 %, "
        f"settling 2 %) for the continuous loop, the delayed discrete loop and the simulation.",
        "",
        f"![Fig. 5]({f5['figure']})",
        "",
        fig5.table(f5),
        "",
        "Where the continuous analysis and the delayed discrete loop differ:",
        "",
        *[f"- {n}" for n in fig5.differences(f5)],
        "",
        "Trend verdicts per method (continuous / delayed discrete / simulated):",
        "",
        *[f"- {v['trend']}: " + " / ".join(
            "yes" if v["methods"][m]["holds"] else "no" for m in fig5.METHODS)
          for v in f5["verdicts"]],
        "",
        "## 4. Stability",
        "",
        "Routh bound (21) against the largest stable ki of the Tustin loop with the one-sample "
        "delay (iaac.analysis.discrete_ki_bound), over ke, at T = 1 ms and 0.25 ms. Where a "
        "curve stops, no ki > 0 is stable: the admittance itself cannot hold that contact with "
        "the delay.",
        "",
        f"![stability]({st['figure']})",
        "",
        stability.table(st),
        "",
        f"η: the traditional laws read literally (Ω updated once per sample, no T), bisection "
        f"({st['eta_bisection_steps']} steps) on simulated divergence of a 1 N force step over "
        f"{st['eta_criterion_seconds']:g} s (the envelope of |f − fd| over the last tenth larger "
        f"than over the tenth before the middle). The stated bound Tb/(Tb + m) does not depend "
        f"on ke; the true limit does, and on the update order.",
        "",
        "## 5. Section 4: simulation (Figs. 7–9)",
        "",
        "IAAC m = 1, b = 300, k = 0, ki = 20 against the traditional velocity form m = 0.4, "
        "b = 60, k = 0, η = 0.5. Force error e = f − fd of the true contact force, per phase: "
        "fixed position 0–10 s, recovery after the curvature jump 10–20 s (peak; settling: "
        "until |e| stays within 110 % of the steady band, and within ±0.1 N), sinusoidal surface "
        "20–30 s (steady band). The last column is the band of the filtered measured signal.",
        "",
        f"![section 4]({s4['figure']})",
        "",
        "Filters, checked on the exact sampled loop (filter transfer function included; "
        "pole radius < 1 is stable), and for the FIRs with discrete_ki_bound at the equivalent "
        "delay 1 + group delay:",
        "",
        section4.table(s4),
        "",
        f"Analytic prediction of the steady band, A·|F/N(jω)| (18, typo corrected): IAAC "
        f"{s4['prediction']['iaac']:.5f} N (A b ω²/ki = {s4['prediction']['iaac_approx']:.5f} N),"
        f" traditional (continuous reading, an integral gain η) "
        f"{s4['prediction']['traditional']:.4f} N.",
        "",
        "## 6. Section 5 on the full stack (Figs. 10–13)",
        "",
        *section5_text(s5),
        "",
        "## 7. Calculation accuracy of (14)",
        "",
        f"m = 1, b = 300, k = 0, ki = 20, T = 1 ms; drift max|ex − ref| / max|ref| against (14) "
        f"evaluated in double-double, over {acc['duration_s']:g} s. Open loop: white-noise force "
        f"error ±1 N. Closed loop: spring ke = {acc['ke_closed_loop']:g} N/m, one-sample delay, "
        f"fd = 5 N, ±1 N noise on the measured force, the reference running the same loop in "
        f"double-double (its force error rounded to float64 as it enters the law, which bounds "
        f"the yardstick's exactness in closed loop at ~1e-17).",
        "",
        f"![accuracy]({acc['figure']})",
        "",
        accuracy.table(acc),
        "",
    ]
    return "\n".join(parts)


def section5_text(s5: dict[str, Any]) -> list[str]:
    """Section 6 of the report: the stack, the choices, the table and the two figures."""
    fir, fx, cs = s5["fir"], s5["fixed_point"], s5["curved_surface"]
    qu = s5["position_quantum"]
    return [
        f"Every run is `iaac run`'s path without its supervisor (heartbeats, recorder): the "
        f"TOML configuration (the "
        f"embedded default with a few keys changed) → {s5['stack']}, at "
        f"{s5['rate_hz']:g} Hz. Gains m = {s5['gains']['m']:g}, b = {s5['gains']['b']:g}, "
        f"k = {s5['gains']['k']:g}, ki = {s5['gains']['ki']:g} ({s5['gains']['realization']}, "
        f"u_max = {s5['gains']['u_max']:g} N).",
        "",
        f"- FIR in the loop: {fir['taps']} taps, cutoff {fir['cutoff_hz']:g} Hz, "
        f"{fir['window']} window (stop band from {fir['stopband_edge_hz']:.0f} Hz, "
        f"{fir['stopband_attenuation_db']:.0f} dB), linear phase: "
        f"{fir['group_delay_samples']:g} samples = {fir['group_delay_ms']:g} ms of delay; the "
        f"configuration's stability check runs the loop with {fir['loop_delay_samples']} samples "
        f"of delay (this and the one-sample measurement delay), whose largest stable ki is "
        f"{fir['ki_bound_at_loop_delay']:.3g} at ke = {s5['ke']:g} N/m: ki = "
        f"{s5['gains']['ki']:g} is well inside (section 4's ki = 20 with a 31-tap FIR is not).",
        f"- Sign (DESIGN §2.6): the law's f is the task-frame force, positive in compression. "
        f"The emulated sensor reads pressing as negative along its z (the flange points down), "
        f"as the paper's does; the configuration maps it to the task frame. The paper's "
        f"fd = {fx['setup']['fd_paper']} is a sensor-frame value, so the task-frame fd is "
        f"{fx['setup']['fd_task_frame']}: pressing from 0 to 20 N, period 5 s.",
        f"- Noise uniform ±{s5['noise_n']:g} N on each force channel (seed {s5['seed']}); each "
        f"experiment also runs with the noise off, where the sensor reads the contact force "
        f"itself (to 1 mN): that run's error is the stack's own (loop, drives, encoders); and "
        f"once more noise-free on drives with {s5['fine_encoder']['counts_per_rev']:.0f}-count "
        f"encoders (`bus.emulator.drives.encoder_counts_per_rev`), where the whole-count targets no "
        f"longer show, to compare with the linear loop.",
        f"- Fixed point: {fx['setup']['surface']}, the default approach (5 mm/s, the law on at "
        f"1 N), then {fx['setup']['periods']} periods of fd holding xd. The approach meets the "
        f"surface at 1 N while fd(0) = 0: the first {fx['setup']['transient_s']:g} s of the "
        f"hold are the initial transient, left out of the band.",
        f"- Curved surface: the default task unchanged — approach, a quintic loading to "
        f"{cs['setup']['fd_n']:g} N in 1 s held 2 s, then {cs['setup']['move_mm']:.0f} mm along "
        f"x in {cs['setup']['move_s']:.0f} s (quintic time law) over "
        f"{cs['setup']['surface']}, which the law does not know.",
        f"- The emulated arm is neither rigid nor continuous: the drives' position loop has no "
        f"integral and yields under the contact torque (the contact stiffness the arm presents "
        f"is {s5['ke_effective']:.0f} N/m against the surface's {s5['ke']:g} N/m, fitted from "
        f"the noise-free fixed-point run), and the drives take their targets in whole encoder "
        f"counts ({qu['counts_per_rev']:.0f} per revolution: {qu['tip_step_um']:.2f} µm of tip "
        f"height, {qu['force_n']:.3f} N of contact force per count of the joint with the "
        f"longest lever).",
        "",
        section5.table(s5),
        "",
        f"![section 5, fixed point]({fx['figure']})",
        "",
        f"![section 5, curved surface]({cs['figure']})",
    ]
