"""``iaac analyze``: stability and step response of one IAAC axis (see :mod:`iaac.analysis`)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

from iaac._cli import Exit, InputError

if TYPE_CHECKING:
    from iaac.analysis import Analysis

_DESCRIPTION = """\
Analyze one force axis of integral adaptive admittance control in contact with a spring
environment: the Routh bound on ki (eq. 21), stability and poles of the continuous loop and of
the sampled loop with its measurement delay, the unit force-step response (rise time, overshoot,
settling time, steady-state error), gain and phase margins, and the largest stable ki of the
sampled loop. ki = 0 is the plain admittance (the integrator cancels).

The analysis answers on the range the engine accepts (m from 1e-6 to 1e6, k T^2/m <= 1,
b T/m <= 10, ki T <= 1, T = dt) with the contact number ke T^2/m from 1e-12 to 1e12; outside it
the command says which parameter is out of that range and exits 2.

Exit status: 0 when both loops are stable, 1 when either is unstable, 2 on bad input or input
out of the range the analysis is accurate for."""


def register(subparsers: Any) -> None:
    """Add the ``analyze`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "analyze",
        help="stability and step response of one IAAC axis",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    gains = parser.add_argument_group("axis parameters")
    gains.add_argument(
        "--m", type=float, required=True, metavar="KG", help="virtual mass (kg), > 0"
    )
    gains.add_argument(
        "--b", type=float, required=True, metavar="NS_PER_M", help="virtual damping (N s/m), >= 0"
    )
    gains.add_argument(
        "--k", type=float, required=True, metavar="N_PER_M", help="virtual stiffness (N/m), >= 0"
    )
    gains.add_argument(
        "--ki",
        type=float,
        required=True,
        metavar="PER_S",
        help="integral gain of the force error (1/s), >= 0",
    )
    gains.add_argument(
        "--ke",
        type=float,
        required=True,
        metavar="N_PER_M",
        help="contact stiffness of environment and arm (N/m), > 0",
    )
    gains.add_argument(
        "--dt", type=float, required=True, metavar="S", help="control period (s), > 0"
    )
    gains.add_argument(
        "--delay",
        type=int,
        default=1,
        metavar="SAMPLES",
        help="measurement delay of the sampled loop in samples (default: 1)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the analysis as JSON instead of a table"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Run the analysis; print a table or JSON; return 0 if both loops are stable, else 1."""
    from iaac import analysis

    params = (args.m, args.b, args.k, args.ki, args.ke, args.dt, args.delay)
    try:
        analysis.validate_parameters(*params)
        result = analysis.analyze(*params)
    except (TypeError, ValueError) as exc:  # OutOfRangeError included
        raise InputError(str(exc)) from exc
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, allow_nan=False))
    else:
        _print_table(result)
    return Exit.OK if result.stable else Exit.NEGATIVE


def _num(x: float, fmt: str = ".4g", scale: float = 1.0, unit: str = "") -> str:
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x * scale:{fmt}}{unit}"


def _pole(p: complex, fmt: str) -> str:
    if p.imag == 0.0:
        return f"{p.real:{fmt}}"
    sign = "+" if p.imag > 0 else "-"
    return f"{p.real:{fmt}} {sign} {abs(p.imag):{fmt}}j"


def _yes_no(stable: bool) -> str:
    return "[green]yes[/green]" if stable else "[bold red]NO[/bold red]"


def _print_table(r: Analysis) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(file=sys.stdout, highlight=False)
    console.print(
        f"[bold]IAAC axis[/bold]: m={r.m:g} b={r.b:g} k={r.k:g} ki={r.ki:g} "
        f"ke={r.ke:g} dt={r.dt:g} delay={r.delay} (SI units)"
    )
    console.print(f"Routh bound on ki, eq. (21):        {_num(r.routh_bound, '.6g')} 1/s")
    if r.discrete_ki_floor > 0.0:
        console.print(
            f"stable ki of the sampled loop:      {_num(r.discrete_ki_floor, '.6g')} to "
            f"{_num(r.discrete_ki_bound, '.6g')} 1/s"
        )
    else:
        console.print(f"ki bound of the sampled loop:       {_num(r.discrete_ki_bound, '.6g')} 1/s")

    table = Table(show_header=True, header_style="bold")
    table.add_column("")
    table.add_column("continuous")
    table.add_column(f"sampled, delay {r.delay}")
    table.add_row("stable", _yes_no(r.continuous_stable), _yes_no(r.discrete_stable))
    table.add_row(
        "poles",
        "\n".join(_pole(p, ".5g") for p in r.continuous_poles),
        "\n".join(_pole(p, ".6f") for p in r.discrete_poles),
    )
    table.add_row("max |pole|", "—", _num(r.discrete_pole_radius, ".6f"))
    for label, attr, scale, unit, fmt in (
        ("rise time (10–90 %)", "rise_time", 1e3, " ms", ".4g"),
        ("overshoot", "overshoot", 1.0, " %", ".4g"),
        ("settling time (2 %)", "settling_time", 1e3, " ms", ".4g"),
        ("steady-state error", "steady_state_error", 1.0, "", ".3g"),
    ):
        table.add_row(
            label,
            _num(getattr(r.continuous_step, attr), fmt, scale, unit),
            _num(getattr(r.discrete_step, attr), fmt, scale, unit),
        )
    table.add_row(
        "gain margin", _num(r.continuous_margins.gain_margin), _num(r.discrete_margins.gain_margin)
    )
    table.add_row(
        "phase margin",
        _num(r.continuous_margins.phase_margin, ".4g", unit="°"),
        _num(r.discrete_margins.phase_margin, ".4g", unit="°"),
    )
    console.print(table)
    for note in r.notes:
        console.print(f"note: {note}")
    if r.stable:
        console.print("[green]both loops are stable[/green]")
    else:
        which = [
            name
            for name, ok in (("continuous", r.continuous_stable), ("sampled", r.discrete_stable))
            if not ok
        ]
        console.print(f"[bold red]unstable: {' and '.join(which)} loop[/bold red]")
