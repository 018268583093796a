"""Mutated configuration files, in bulk: through the loader and through ``iaac run --config`` on
the virtual clock, never a traceback, never a hang, every refusal one line naming a key.

The corpus is the commented default mutated from a fixed seed: lines deleted or duplicated,
values' types flipped, bytes flipped, invalid UTF-8, arrays made huge, nesting made deep, the
empty file, a directory in place of the file."""

from __future__ import annotations

import gc
import random
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from iaac._cli.exits import Exit
from iaac.cli import main
from iaac.errors import ConfigError
from iaac.run import config

SEED = 20261218
LOADER_FILES = 2400
RUN_FILES = 240
#: Longest line a refusal may take on stderr (a 300 000-element array must not be echoed).
MAX_LINE = 600

_VALUE = re.compile(r"^(\s*[A-Za-z_][\w-]*\s*=\s*)(.+?)(\s*(#.*)?)$")
_FLIPS = [
    '"text"',
    "true",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "[]",
    "[1, 2]",
    "{}",
    '{ kind = "none" }',
    "[[1.0]]",
    "18446744073709551617",
    '""',
    "1979-05-27T07:32:00Z",
]


def _mutate(text: str, rng: random.Random) -> bytes:
    lines = text.splitlines()
    kind = rng.randrange(9)
    if kind == 0:  # delete lines
        for _ in range(rng.randint(1, 8)):
            del lines[rng.randrange(len(lines))]
    elif kind == 1:  # duplicate a line (a key written twice, a table twice)
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif kind in (2, 3, 4):  # a value's type or size flipped
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(lines))
            m = _VALUE.match(lines[i])
            if m:
                lines[i] = m.group(1) + rng.choice(_FLIPS)
    elif kind == 5:  # a number scaled near a boundary or far beyond
        i = rng.randrange(len(lines))
        m = _VALUE.match(lines[i])
        if m and re.fullmatch(r"-?[\d.]+(e-?\d+)?", m.group(2)):
            factor = rng.choice([0.0, -1.0, 1 + 1e-9, 1 - 1e-9, 1e-12, 1e12, 10.0, 0.1])
            lines[i] = m.group(1) + repr(float(m.group(2)) * factor)
    elif kind == 6:  # huge array or deep nesting in place of a value
        i = rng.randrange(len(lines))
        m = _VALUE.match(lines[i])
        if m:
            n = rng.choice([1000, 100_000, 300_000])
            value = (
                "[" + ", ".join(["1.0"] * n) + "]"
                if rng.random() < 0.5
                else "[" * (n // 100) + "]" * (n // 100)
            )
            lines[i] = m.group(1) + value
    data = "\n".join(lines).encode()
    if kind == 7:  # bytes flipped
        b = bytearray(data)
        for _ in range(rng.randint(1, 6)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        data = bytes(b)
    elif kind == 8:  # invalid UTF-8 or a truncation
        cut = rng.randrange(len(data))
        data = data[:cut] + (b"\xff\xfe\xc3" if rng.random() < 0.5 else b"")
    return data


def corpus(n: int, seed: int) -> Iterator[bytes]:
    rng = random.Random(seed)
    yield b""
    for _ in range(n - 1):
        yield _mutate(config.DEFAULT_TOML, rng)


def test_thousands_of_mutated_files_are_loaded_or_refused_by_key() -> None:
    refused = accepted = 0
    for data in corpus(LOADER_FILES, SEED):
        try:
            config.loads_bytes(data)
        except ConfigError as exc:
            refused += 1
            message = str(exc)
            assert exc.key, message
            assert "\n" not in message and len(message) <= MAX_LINE, message[:MAX_LINE]
        else:
            accepted += 1
    # The corpus is not trivial: both verdicts occur, refusals by far the most.
    assert refused > LOADER_FILES // 2 and accepted > 0, (refused, accepted)


def test_hundreds_of_mutated_files_through_iaac_run_end_in_a_status(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    seen: dict[int, int] = {}
    path = tmp_path / "c.toml"
    for data in corpus(RUN_FILES, SEED + 1):
        path.write_bytes(data)
        status = main(
            [
                "run",
                "--config",
                str(path),
                "--clock",
                "virtual",
                "--duration",
                "0.2",
                "--telemetry",
                "",
                "--socket",
                "",
            ]
        )
        out, err = capsys.readouterr()
        assert "Traceback" not in out + err
        assert status in (Exit.OK, Exit.USAGE, Exit.FAULT, Exit.STOPPED), (status, err)
        if status == Exit.USAGE:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("iaac run: "), err[:MAX_LINE]
            assert len(lines[0]) <= MAX_LINE + 100, lines[0][:MAX_LINE]
        seen[status] = seen.get(status, 0) + 1
    assert seen.get(Exit.USAGE, 0) > RUN_FILES // 2, seen
    # Every run returned with its engine ended: no accepted file makes a stop that never ends.
    gc.collect()
    assert "iaac-cycle" not in _threads()


def _threads() -> list[str]:
    return [Path(t, "comm").read_text().strip() for t in Path("/proc/self/task").iterdir()]


def test_a_directory_or_a_missing_file_is_refused_naming_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for where in (tmp_path, tmp_path / "missing.toml"):
        assert main(["run", "--config", str(where), "--clock", "virtual"]) == Exit.USAGE
        line = capsys.readouterr().err.strip()
        assert "\n" not in line and "--config" in line, line
