"""Item 7: does (14) "improve calculation accuracy"? The float64 drift of the two realizations.

The same law (m 1, b 300, k 0, ki 20, T = 1 ms: the section 4 set, k = 0 putting a double pole
of (14) at z = 1) is run in float64 as eq. (14) verbatim (``DirectForm``) and as the cascade
(integrator → Tustin admittance, the default), and in double-double (~32 digits) as (14); the
drift is ``max |ex − ref| / max |ref|`` up to each checkpoint. Two cases, both seeded:

* open loop: white-noise force error uniform in ±1 N (as in iaac-core's accuracy example);
* closed loop: each realization in its own loop with a bilateral spring ke = 27 000 N/m and the
  one-sample delay, fd = 5 N, ±1 N white noise on the measured force; the reference runs the
  same loop in double-double.

The double-double cascade against the double-double (14) (``reference_cross``) shows how exact
the yardstick is. The run is one Rust call per case (:func:`iaac._core.accuracy_drift`): an hour
at 1 kHz, 3.6 million samples per realization, takes about two seconds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from iaac import _core
from iaac.reproduce._common import DT, Advance, Claim, figure, no_progress

PARAMS = {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 20.0}
KE = 27_000.0
CHECKPOINTS_FULL = (4.0, 30.0, 300.0, 3600.0)
CHECKPOINTS_QUICK = (4.0, 30.0, 120.0)
#: The cascade must stay below this relative drift over the run (the claim tested in the suite).
CASCADE_LIMIT = 1e-10


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 2


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Both cases; draws ``accuracy.png``."""
    checkpoints = list(CHECKPOINTS_QUICK if quick else CHECKPOINTS_FULL)
    cases = {}
    for name, ke in (("open_loop", None), ("closed_loop", KE)):
        advance(f"accuracy: {name.replace('_', ' ')}, {checkpoints[-1]:g} s at 1 kHz")
        cases[name] = dict(_core.accuracy_drift(**PARAMS, dt=DT, checkpoints=checkpoints, ke=ke))
    fig = figure(out / "accuracy.png", lambda axes: _draw(axes, cases), ncols=2,
                 size=(11.0, 4.0))
    return {"params": PARAMS, "dt": DT, "ke_closed_loop": KE, "fd_closed_loop": 5.0,
            "noise_n": 1.0, "seed": 0x1AAC, "duration_s": checkpoints[-1],
            "cases": cases, "cascade_limit": CASCADE_LIMIT, "figure": fig}


def _draw(axes: Any, cases: dict[str, Any]) -> None:
    for ax, (name, c) in zip(axes.flat, cases.items(), strict=True):
        for key, label in (("direct", "direct form (14)"), ("cascade", "cascade"),
                           ("reference_cross", "double-double cascade vs (14)")):
            ax.loglog(c["t"], [max(v, 1e-30) for v in c[key]], "o-", label=label)
        ax.set_title(name.replace("_", " "))
        ax.set_xlabel("run length (s)")
        ax.set_ylabel("max |ex − ref| / max |ref|")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)


def claims(r: dict[str, Any]) -> list[Claim]:
    """Rows: is (14) accurate (drift below :data:`CASCADE_LIMIT`), open and closed loop."""
    rows = []
    for name, c in r["cases"].items():
        d, k = c["direct"][-1], c["cascade"][-1]
        rows.append(Claim(
            id=f"accuracy.{name}", item=7,
            claim="the z-domain difference equation (14) computes the law accurately (the "
                  f"paper: it \"improves calculation accuracy\"); {name.replace('_', ' ')}, k = 0",
            measurement=(f"drift after {c['t'][-1]:g} s at 1 kHz: direct (14) {d:.2e}, cascade "
                         f"{k:.2e} (yardstick exact to {max(c['reference_cross']):.0e})"),
            holds=bool(d <= CASCADE_LIMIT),
            why=("with k = 0 (14) has a double pole at z = 1: its rounding errors are integrated "
                 "twice and grow without bound, while the cascade's integrator and admittance "
                 "each keep them bounded" if name == "open_loop" else
                 "closed through the spring the double pole moves inside the unit circle, so "
                 f"(14)'s rounding no longer accumulates: accurate enough (< {CASCADE_LIMIT:.0e}), "
                 f"though {d / k:.0f}× the cascade's drift")))
    return rows


def table(r: dict[str, Any]) -> str:
    """Markdown table of the drift at every checkpoint."""
    lines = ["| case | t (s) | direct (14) | cascade | yardstick (dd cascade vs dd (14)) |",
             "|---|---|---|---|---|"]
    for name, c in r["cases"].items():
        for i, t in enumerate(c["t"]):
            lines.append(f"| {name.replace('_', ' ')} | {t:g} | {c['direct'][i]:.3e} | "
                         f"{c['cascade'][i]:.3e} | {c['reference_cross'][i]:.1e} |")
    return "\n".join(lines)
