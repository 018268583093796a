"""`iaac config --check` accepts a run file exactly when the engine does.

The engine's verdict is the one a run meets: the file read as ``iaac._core.RunConfig`` and an
``iaac._core.Engine`` constructed on it, on the virtual clock (construction runs every check the
engine makes before its start and starts nothing; see the test of that below). The check's
verdict is ``iaac config --check FILE`` through the command line's own ``main``, in-process, and a
sample of the same files through a real ``python -m iaac config --check``.

The files are generated from the schema itself: its keys are the default's
(``RunConfig.default().to_json()``: every key of the schema is in the default), and each key's
values are drawn near its boundaries and beyond — the default, scaled (×0, ×−1, ×(1 ± 1e-9),
×10^k for k in −12..12), the ends of the range the schema's checks hold it to
(``RunConfig.ranges()``, produced by the checks themselves, nothing re-typed here) and just
outside them, wrong types, NaN and infinities written as TOML's ``nan`` and ``inf``, integers
beyond 64 bits — one to four keys at once. Every refusal must name a key path of the file (or
``(file)``), and not a table where one of its keys is wrong, in a one-line message of at most
300 characters.

The schema's validation ends with the engine's own (``engine_config``), so that nothing it lets
through is refused later; a refusal that only the engine's validation makes is keyed
``(engine)``, which is no key of the file: such a file is one the schema's checks accepted and
the engine refused — a disagreement, printed with the file and both verdicts like any other.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import io
import json
import math
import re
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iaac import _core
from iaac.cli import main

#: Generated files the property judges (distinct ones; at least this many).
EXAMPLES = 5000
#: Of those, how many also go through a real `python -m iaac config --check`.
SUBPROCESS_SAMPLE = 50
#: The longest message a refusal may have.
MAX_MESSAGE = 300

DEFAULT: dict[str, Any] = json.loads(_core.RunConfig.default().to_json())
#: The numeric range of each key, as the schema's own checks state it.
RANGES: dict[str, dict[str, Any]] = {r["key"]: r for r in _core.RunConfig.default().ranges()}
#: Every file runs on the virtual clock.
VIRTUAL = ("cycle", "clock")

PathT = tuple[str | int, ...]


# ---- files from the schema's keys ------------------------------------------------------------


def key_of(path: PathT) -> str:
    """`("controller", "m", 2)` → `controller.m[2]`, as refusals name keys."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def walk(node: Any, path: PathT = ()) -> Iterator[tuple[PathT, Any]]:
    """Every key path of the default below `path` with its value: tables, arrays and their
    elements, scalars."""
    if path:
        yield path, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from walk(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from walk(v, (*path, i))


def toml_value(v: Any) -> str:
    """`v` as an inline TOML value (NaN and the infinities as TOML's `nan`, `inf`, `-inf`)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_text(doc: dict[str, Any]) -> str:
    """A document whose top-level values are sections (or, changed, anything else)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def change(user: dict[str, Any], path: PathT, value: Any) -> None:
    """Sets `path` to `value` in the file `user` (which holds only what differs from the
    default): tables are given key by key; an array, which replaces the default's, is copied
    whole from the default and changed inside. A path through something an earlier change
    replaced by another type is left alone."""
    node: Any = user
    default: Any = DEFAULT
    for n, seg in enumerate(path[:-1]):
        nxt = path[n + 1]
        if isinstance(node, list):
            if not isinstance(seg, int) or seg >= len(node):
                return
            node, default = node[seg], None
            continue
        if not isinstance(node, dict) or not isinstance(seg, str):
            return
        d = default.get(seg) if isinstance(default, dict) else None
        if seg not in node:
            if isinstance(nxt, int) and not isinstance(d, list):
                return
            node[seg] = copy.deepcopy(d) if isinstance(nxt, int) else {}
        node, default = node[seg], d
        if isinstance(nxt, int) and not isinstance(node, list):
            return
        if isinstance(nxt, str) and not isinstance(node, dict):
            return
    last, value = path[-1], copy.deepcopy(value)
    if (isinstance(node, list) and isinstance(last, int) and last < len(node)) or (
        isinstance(node, dict) and isinstance(last, str)
    ):
        node[last] = value


def file_of(changes: list[tuple[PathT, Any]]) -> str:
    user: dict[str, Any] = {"cycle": {"clock": "virtual"}}
    for path, value in changes:
        change(user, path, value)
    return toml_text(user)


def learned_choices(path: PathT) -> list[str]:
    """The names a string key takes, read from the schema's refusal of a name it does not know
    (only for strings: nothing states their choices as data)."""
    try:
        _core.RunConfig.from_toml(file_of([(path, "\u00a7")]))
    except _core.ConfigError as e:
        return re.findall(r'"([^"\\]*)"', e.allowed)[:12]
    return []


HUGE = [2**63 - 1, 2**63, 2**64, -(2**63), -(2**63) - 1, 10**30]
SPECIAL = [math.nan, math.inf, -math.inf]


def numbers(path: PathT, v: float | int) -> list[Any]:
    """Values of a numeric key near its boundaries and beyond."""
    x = float(v)
    out: list[Any] = [v, 0.0 * x, -x, x * (1 + 1e-9), x * (1 - 1e-9)]
    out += [x * 10.0**k for k in range(-12, 13)]
    if x == 0.0:
        out += [10.0**k for k in (-12, -6, -3, -1, 0, 1, 3, 6, 12)] + [-1.0, -1e-12]
    r = RANGES.get(key_of(path))
    if r is not None:
        for end, outward in ((r["low"], -math.inf), (r["high"], math.inf)):
            if math.isfinite(end):
                out += [
                    end,
                    math.nextafter(end, outward),
                    math.nextafter(end, -outward),
                    end * (1 + 1e-9),
                    end * (1 - 1e-9),
                    end - 1,
                    end + 1,
                ]
        if math.isfinite(r["low"]) and math.isfinite(r["high"]):
            out.append((r["low"] + r["high"]) / 2)
    out += SPECIAL
    if isinstance(v, int):
        # An integer key: the same values as integers (where whole), the floats are wrong types.
        ints = {
            round(y) for y in out if isinstance(y, float) and math.isfinite(y) and abs(y) < 2**70
        }
        out += [*sorted(ints), v - 1, v + 1]
    elif x.is_integer() and abs(x) < 2**53:
        out.append(int(x))  # an integer where a float is expected
    out += HUGE
    return out


def wrong_types(v: Any) -> list[Any]:
    return ["text", True, {"x": 1}, [], [v], [[v]]]


def candidates(path: PathT, v: Any) -> list[Any]:
    """What a generated file writes at `path` (whose default is `v`)."""
    if isinstance(v, bool):
        return [True, False, 1, "true", 0.5, [v]]
    if isinstance(v, (int, float)):
        return numbers(path, v) + wrong_types(v)
    if isinstance(v, str):
        return [
            v,
            "",
            "x" * 15,
            "x" * 16,
            "x" * 20,
            "a/b",
            "a b",
            v.upper(),
            v + "x",
            v[:-1],
            *learned_choices(path),
            1,
            1.5,
            True,
            [v],
            {"x": v},
        ]
    if isinstance(v, list):
        shapes: list[Any] = [v, v[:-1], [*v, v[-1]] if v else [0.0], [], [v], ["text"] * len(v)]
        if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            shapes += [v[0], [math.nan, *v[1:]], [*v[:-1], math.inf]]
        return [*shapes, "text", 1.0, {"x": 1}]
    if isinstance(v, dict):
        return [{}, "text", 1.0, [], [v], True]
    raise TypeError(v)


LEAVES: list[tuple[PathT, list[Any]]] = [
    (path, candidates(path, v))
    for path, v in walk(DEFAULT)
    # Every file runs on the virtual clock: neither it nor its section is changed.
    if path[: len(VIRTUAL)] != VIRTUAL and path != VIRTUAL[:1]
]


def picked(picks: list[tuple[int, int]]) -> str:
    """The file of changes picked by index: a key of :data:`LEAVES`, and one of its values."""
    # Hypothesis favours small numbers: spread them over the keys and the values, so that 0, 1,
    # 2 are not always the first few (the whole [bus] table, the default value).
    leaves = [LEAVES[(i * 40503) % len(LEAVES)] for i, _ in picks]
    return file_of(
        [
            (path, values[(j * 40503) % len(values)])
            for (path, values), (_, j) in zip(leaves, picks, strict=True)
        ]
    )


# One to four keys changed at once, each to one of its values (drawn by index: hypothesis shows
# a failing file as a few numbers, and draws them fast).
files = st.lists(
    st.tuples(st.integers(0, 1 << 16), st.integers(0, 1 << 16)), min_size=1, max_size=4
).map(picked)


# ---- the two verdicts ------------------------------------------------------------------------


def check_verdict(path: Path) -> tuple[int, str]:
    """`iaac config --check path` in-process: its exit status and what it wrote to stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["config", "--check", str(path)])
    return status, err.getvalue()


def engine_verdict(data: bytes) -> Exception | None:
    """None when the engine accepts the file (the configuration validated and the engine
    constructed, not started); else the refusal."""
    try:
        engine = _core.Engine(_core.RunConfig.from_bytes(data))
    except Exception as e:  # noqa: BLE001 - any refusal is a verdict, judged below
        return e
    if engine.finished:
        return RuntimeError("constructing the engine ran it")
    return None


SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def is_key_path(key: str, user: dict[str, Any]) -> bool:
    """Whether `key` names a place in the file: a key of the file or of the default it is merged
    over (an index into a one-number per-axis value included), or a key missing from a table
    that is there; or the file itself."""
    if key == "(file)":
        return True
    parts = key.split(".")
    nodes: list[Any] = [user, DEFAULT]
    for n, part in enumerate(parts):
        m = SEGMENT.fullmatch(part)
        if m is None:
            return False
        name, indices = m.group(1), [int(i) for i in re.findall(r"\d+", m.group(2))]
        found = [node[name] for node in nodes if isinstance(node, dict) and name in node]
        if not found:
            return n > 0 and not indices and any(isinstance(x, dict) for x in nodes)
        for i in indices:
            found = [
                x[i] if isinstance(x, list) else x
                for x in found
                if (isinstance(x, list) and i < len(x))
                or (isinstance(x, (int, float, str)) and i < 6)
            ]
            if not found:
                return False
        nodes = found
    return True


def names_a_table(key: str, user: dict[str, Any], value: str) -> bool:
    """Whether `key` is a table in the file as in the default: a refusal there does not say
    which of its keys is wrong. Except a tagged table (one with a `kind`: a filter, a surface,
    a phase, a profile) refused with the table as its value: serde reads a tagged table whole,
    so that a wrong type inside one is refused at the table (with the type expected)."""

    def at(doc: Any) -> Any:
        node = doc
        for part in key.split("."):
            m = SEGMENT.fullmatch(part)
            if m is None or not isinstance(node, dict) or m.group(1) not in node:
                return None
            node = node[m.group(1)]
            for i in re.findall(r"\d+", m.group(2)):
                if not isinstance(node, list) or int(i) >= len(node):
                    return None
                node = node[int(i)]
        return node

    mine, default = at(user), at(DEFAULT)
    tagged = any(isinstance(t, dict) and "kind" in t for t in (mine, default))
    # A force profile is a value in its own right (a number or a table): its peak or its
    # frequency is refused at the profile.
    if tagged and (value.startswith("{") or key.endswith(".fd")):
        return False
    return isinstance(default, dict) and (mine is None or isinstance(mine, dict))


def judge(text: str, path: Path) -> tuple[bool, list[str]]:
    """Whether the check accepts `text`, and what is wrong with the two verdicts on it (nothing
    when they agree and a refusal is well formed). `path` is a new file (rewriting one file
    costs a flush of it on some file systems)."""
    path.write_text(text)
    try:
        status, err = check_verdict(path)
    except Exception as e:  # noqa: BLE001 - a crash of the check is a finding
        return False, [f"iaac config --check raised {e!r}\n--- file ---\n{text}"]
    refusal = engine_verdict(text.encode())
    check = "accepts" if status == 0 else f"refuses (status {status}): {err.strip()}"
    engine = "accepts" if refusal is None else f"refuses: {type(refusal).__name__}: {refusal}"
    problems = []
    if (status == 0) != (refusal is None):
        problems.append("the verdicts differ")
    if status not in (0, 2):
        problems.append(f"exit status {status}")
    if refusal is not None:
        key = getattr(refusal, "key", None)
        message = str(refusal)
        try:
            user = tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            user = {}
        if not isinstance(refusal, _core.ConfigError):
            problems.append("the engine's refusal is not a ConfigError")
        elif not key or not is_key_path(key, user):
            problems.append(f"the refusal's key {key!r} is not a key path of the file")
        elif names_a_table(key, user, str(getattr(refusal, "value", ""))):
            problems.append(f"the refusal names the table {key!r}, not its key")
        if "\n" in message or not message:
            problems.append("the message is not one line")
        if len(message) > MAX_MESSAGE:
            problems.append(f"the message has {len(message)} characters (> {MAX_MESSAGE})")
        if status != 0 and err.strip() != f"iaac config: {path}: {message}":
            problems.append("the check and the engine give different refusals")
    if not problems:
        return status == 0, []
    return status == 0, [
        f"{'; '.join(problems)}\n--- file ---\n{text}--- iaac config --check {check}\n"
        f"--- engine {engine}\n"
    ]


def test_config_check_accepts_exactly_what_the_engine_accepts(tmp_path: Path) -> None:
    seen: dict[str, int] = {}
    findings: list[str] = []
    started = time.perf_counter()

    # Drawn files repeat (a value equal to the default, the same change twice): more draws than
    # distinct files are needed.
    @settings(
        max_examples=int(EXAMPLES * 1.8),
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(files)
    def property_(text: str) -> None:
        if text in seen:
            return
        work = tmp_path / f"run-{len(seen)}.toml"
        accepted, found = judge(text, work)
        work.unlink()
        seen[text] = int(accepted)
        findings.extend(found)

    property_()
    elapsed = time.perf_counter() - started
    accepted = sum(seen.values())
    print(
        f"{len(seen)} distinct files ({accepted} accepted, {len(seen) - accepted} refused) "
        f"in {elapsed:.1f} s; {len(findings)} findings"
    )
    for f in findings:
        print(f)
    assert not findings, f"{len(findings)} disagreements or malformed refusals (printed above)"
    assert len(seen) >= EXAMPLES, f"only {len(seen)} distinct files"
    assert 0.05 * len(seen) < accepted < 0.95 * len(seen), "the files hardly probe a boundary"

    # The in-process verdict is the command line's: a sample through a real process.
    sample = sorted(seen)[:: max(1, len(seen) // SUBPROCESS_SAMPLE)][:SUBPROCESS_SAMPLE]
    files_ = []
    for i, text in enumerate(sample):
        f = tmp_path / f"sample-{i}.toml"
        f.write_text(text)
        files_.append(f)

    def real(f: Path) -> tuple[int, str]:
        p = subprocess.run(
            [sys.executable, "-m", "iaac", "config", "--check", str(f)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        return p.returncode, p.stderr

    with ThreadPoolExecutor(max_workers=3) as pool:
        outcomes = list(pool.map(real, files_))
    for f, (code, err) in zip(files_, outcomes, strict=True):
        assert (code, err) == check_verdict(f), f"{f.read_text()}: {code} {err}"
    assert {code for code, _ in outcomes} == {0, 2}


# ---- constructing the engine starts nothing --------------------------------------------------


def _threads() -> list[str]:
    return sorted(Path(t, "comm").read_text().strip() for t in Path("/proc/self/task").iterdir())


@pytest.mark.parametrize(
    "text",
    [
        "",
        '[bus]\ninterface = "eth-nonexistent"\n',
        '[controller.filter]\nkind = "first_order"\ncutoff_hz = 30.0\n',
    ],
)
def test_constructing_the_engine_starts_no_bus_and_no_thread(text: str) -> None:
    gc.collect()  # engines an earlier test left for the collector join their threads now
    before = _threads()
    engine = _core.Engine(_core.RunConfig.from_toml('[cycle]\nclock = "virtual"\n' + text))
    assert _threads() == before, "no thread started (not the cycle's, not the bus's)"
    assert not engine.finished
    assert engine.stats()["cycles"] == 0 and len(engine.drain()) == 0
    with pytest.raises(RuntimeError, match="not running"):
        engine.send(_core.Start())
    del engine
    assert _threads() == before


# ---- past disagreements: the check and the engine now refuse them alike, by the same key -----

APPROACH = '[[task.phases]]\nkind = "approach"\ncontact_force = 1.0\n'


@pytest.mark.parametrize(
    ("text", "key"),
    [
        # Not a whole number of microseconds (312.5 µs).
        ("[cycle]\nrate_hz = 3200", "cycle.rate_hz"),
        # A whole number of microseconds, but not 1 to 255 of one unit (1001 µs): the check accepted
        # it and only the engine's own validation refused it, under "(engine)".
        ("[cycle]\nrate_hz = 999.000999000999", "cycle.rate_hz"),
        # Below the slowest rate the drives can be told (255 ms).
        ("[cycle]\nrate_hz = 1.0", "cycle.rate_hz"),
        # A Kaiser window's attenuation outside what the core designs.
        (
            '[controller.filter]\nwindow = "kaiser"\nattenuation_db = 10.0',
            "controller.filter.attenuation_db",
        ),
        # A window nobody designs.
        ('[controller.filter]\nwindow = "parzen"', "controller.filter.window"),
        # A table where a name belongs: refused as "controller.filter" = "x" before.
        ('[controller.filter]\nwindow = { x = "hamming" }', "controller.filter.window"),
        # An even FIR.
        ("[controller.filter]\ntaps = 16", "controller.filter.taps"),
        # A FIR whose transition band reaches the Nyquist frequency, which the cycle's design
        # refuses: refused as the table "controller.filter" before, and with allow_unstable (no
        # stability check, so no design) only by the engine, as "(engine)".
        ("[controller.filter]\ncutoff_hz = 499.0", "controller.filter.cutoff_hz"),
        (
            "[controller]\nallow_unstable = true\n[controller.filter]\ncutoff_hz = 499.0",
            "controller.filter.cutoff_hz",
        ),
        # Longer than a Linux interface name (15 characters).
        ('[bus]\ninterface = "abcdefghijklmnopqrst"', "bus.interface"),
        # A hold above the force limit (50 N).
        ('[[task.phases]]\nkind = "hold"\nduration = 2.0\nfd = 80.0', "task.phases[0].fd"),
        # Angular rates that are 0 in radians, the engine's unit ("(engine)" before).
        (
            "[safety]\nreference_angular_acceleration_deg_s2 = 5e-324",
            "safety.reference_angular_acceleration_deg_s2",
        ),
        (
            "[safety]\nreference_angular_speed_deg_s = 5e-324",
            "safety.reference_angular_speed_deg_s",
        ),
        (
            "[arm]\njoint_speed_limit_deg_s = [90, 90, 5e-324, 90, 90, 90, 90]",
            "arm.joint_speed_limit_deg_s[2]",
        ),
        # Approaches and moves the engine's task refuses ("task.phases" with its message before).
        (
            APPROACH + "direction = [0, 0, -1e-200]\nspeed = 0.01\ntimeout = 1.0",
            "task.phases[0].direction",
        ),
        (
            APPROACH + "direction = [0, 0, -1]\nspeed = 5e-324\ntimeout = 0.001",
            "task.phases[0].timeout",
        ),
        (
            '[[task.phases]]\nkind = "move"\nline = { from = [-1e308, 0, 0], to = [1e308, 0, 0] }\n'
            "speed = 0.01\nfd = 1.0",
            "task.phases[0].line.to",
        ),
        (
            '[[task.phases]]\nkind = "move"\nline = { from = [0, 0, 0], to = [nan, 0, 0] }\n'
            "speed = 0.01\nfd = 1.0",
            "task.phases[0].line.to[0]",
        ),
        # A refusal of 304 characters before.
        ("[controller]\nki = [5.0, 5.0, 0.0, 5.0, 5.0, 5.0]", "controller.ki[2]"),
    ],
)
def test_past_disagreements_are_refused_alike_by_their_key(
    text: str, key: str, tmp_path: Path
) -> None:
    text = '[cycle]\nclock = "virtual"\n' + text.replace("[cycle]\n", "") + "\n"
    path = tmp_path / "run.toml"
    accepted, findings = judge(text, path)
    assert not accepted and not findings, "\n".join(findings)
    with pytest.raises(_core.ConfigError) as info:
        _core.Engine(_core.RunConfig.from_toml(text))
    assert info.value.key == key, str(info.value)
    _, err = check_verdict(path)
    assert err == f"iaac config: {path}: {info.value}\n"


@pytest.mark.parametrize("rate", [4000.0, 3125.0, 999.999999, 1000.0 / 255.0, 20000.0])
def test_rates_the_engine_runs_both_accept(rate: float, tmp_path: Path) -> None:
    """Periods 0x60C2 expresses, the slowest (255 ms) and the fastest (50 µs) included;
    999.999999 Hz is a period of 1 ms to the nearest nanosecond, which is what the engine runs.
    Gains the sampled analysis describes at every one of them, without a filter."""
    text = (
        f'[cycle]\nclock = "virtual"\nrate_hz = {rate!r}\n[controller]\nm = 100.0\n'
        'ki = 0.1\nallow_unstable = true\n[controller.filter]\nkind = "none"\n'
    )
    accepted, findings = judge(text, tmp_path / "run.toml")
    assert accepted and not findings, "\n".join(findings)
