"""The task profile of a sweep scenario: fd(t), xd(t) and the surface xe(t) given as profiles in
the specification, and the task's phases, each reported with its error band.

The profiles use the run configuration's profile tables (``iaac config --default`` shows them):
a number (a constant) or ``{ kind = "constant" | "step" | "ramp" | "sinusoid" | "quintic" |
"piecewise", ... }`` — the kinds of ``iaac_core::profile`` — with time from the start of the run.
``[scenario.phases]`` maps each phase's name to its end time; phase i runs from the end of
phase i − 1 (0 for the first) and adds the columns ``phase_<name>_max_error`` (max |f − fd|) and
``phase_<name>_rms_error`` (RMS(f − fd)) to the table, usable as objectives.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

#: The profile keys of ``[scenario]``: what each replaces in the scenario's template.
PROFILE_KEYS: dict[str, str] = {
    "fd": "the force step (or rise) to `force`",
    "xd": "the constant `gap`",
    "surface": "the still-then-sinusoid surface (surface_amplitude, surface_frequency)",
}
_PHASE_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


class TaskError(ValueError):
    """An invalid profile or phase: ``key`` is its key path, the message what is allowed."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


@dataclass(frozen=True)
class Task:
    """The profiles (checked descriptions as JSON text, by key of :data:`PROFILE_KEYS`: text
    travels to a sweep's workers, a built profile is native) and the phases (name, end time) of
    a scenario."""

    profiles: tuple[tuple[str, str], ...] = ()
    phases: tuple[tuple[str, float], ...] = ()

    def phase_metrics(self) -> tuple[str, ...]:
        """The columns the phases add to the results table."""
        return tuple(
            f"phase_{name}_{band}_error" for name, _ in self.phases for band in ("max", "rms")
        )

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``iaac._core.sweep_batch``: the built profiles, the phase ends."""
        from iaac import Profile

        return {
            **{key: Profile.from_spec(spec, f"scenario.{key}") for key, spec in self.profiles},
            "phase_ends": [end for _, end in self.phases],
        }


def parse_task(table: dict[str, Any], duration: float) -> Task:
    """The profiles and phases of ``[scenario]`` (``table``; other keys are ignored here).

    Raises:
        TaskError: a profile the run configuration's profile rules refuse, or a phase name or
            end out of range.
    """
    import json

    from iaac import Profile
    from iaac.errors import ConfigError

    profiles = []
    for key in PROFILE_KEYS:
        if key not in table:
            continue
        where = f"scenario.{key}"
        try:
            spec = json.dumps(table[key])
        except TypeError as exc:  # a TOML date or time
            raise TaskError(
                where, f"= {table[key]!r} is invalid; allowed: a number or a profile table"
            ) from exc
        try:
            Profile.from_spec(spec, where)  # what the core would refuse, refused now
        except ConfigError as exc:
            raise TaskError(exc.key, f"= {exc.value} is invalid; allowed: {exc.allowed}") from exc
        profiles.append((key, spec))
    raw = table.get("phases", {})
    if not isinstance(raw, dict):
        raise TaskError("scenario.phases", "must be a table of phase name = end time (s)")
    phases = []
    previous = 0.0
    for name, end in raw.items():
        where = f"scenario.phases.{name}"
        if not _PHASE_NAME.match(name):
            raise TaskError(
                where,
                "is not a valid phase name; allowed: lowercase letters, digits "
                "and _, starting with a letter",
            )
        if isinstance(end, bool) or not isinstance(end, (int, float)):
            raise TaskError(where, f"must be a number (the phase's end time, s), got {end!r}")
        if not previous < end <= duration:
            raise TaskError(
                where,
                f"= {end!r} is out of range; allowed: after the previous phase's "
                f"end ({previous:g} s) and at most scenario.duration = "
                f"{duration:g} s",
            )
        phases.append((name, float(end)))
        previous = float(end)
    return Task(tuple(profiles), tuple(phases))
