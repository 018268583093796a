"""``iaac run`` at its edges: files it cannot write refused before the bus is opened, a disk that
fills during the run, signals at any moment of start-up, an internal error, the exit statuses
(iaac._cli.exits) and what the summary says about each."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from iaac._cli.exits import EXIT_TABLE, Exit
from iaac.cli import main
from iaac.run import engine, telemetry
from netns import unavailable
from supervised import wait_for

ENV = {**os.environ, "COLUMNS": "120"}


def iaac_run(
    *argv: str, cwd: Path | None = None, timeout: float = 240
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iaac", "run", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
        cwd=cwd,
        check=False,
    )


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def engine_starts(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the engine starts of in-process runs (a start is the bus being opened)."""
    starts: list[int] = []
    real = engine.NativeEngine.start

    def counted(self: engine.NativeEngine) -> None:
        starts.append(1)
        real(self)

    monkeypatch.setattr(engine.NativeEngine, "start", counted)
    return starts


def _virtual(tmp_path: Path, *argv: str) -> list[str]:
    return ["run", "--clock", "virtual", "--socket", "", *argv]


# ---- files that cannot be written: refused before the bus --------------------------------


@pytest.mark.parametrize(
    ("where", "option", "words"),
    [
        ("missing/t.mcap", "--telemetry", "does not exist"),
        ("a_dir", "--telemetry", "is a directory"),
        ("missing/s.json", "--summary", "does not exist"),
        ("a_dir", "--summary", "is a directory"),
    ],
)
def test_an_output_path_that_cannot_be_written_is_refused_before_the_bus(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    engine_starts: list[int],
    where: str,
    option: str,
    words: str,
) -> None:
    (tmp_path / "a_dir").mkdir()
    other = "--summary" if option == "--telemetry" else "--telemetry"
    argv = _virtual(
        tmp_path,
        option,
        str(tmp_path / where),
        other,
        str(tmp_path / ("s.json" if other == "--summary" else "t.mcap")),
    )
    assert main(argv) == Exit.USAGE
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"iaac run: {option} = ") and words in line, line
    assert engine_starts == [], "the bus was never opened"
    assert not (tmp_path / "t.mcap").exists() and not (tmp_path / "s.json").exists()


def test_a_directory_that_cannot_be_written_is_refused_before_the_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], engine_starts: list[int]
) -> None:
    locked = tmp_path / "ro"
    locked.mkdir()
    if os.geteuid() == 0:
        # root writes through permission bits: a read-only mount is what stops it.
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(locked)],
            capture_output=True,
            text=True,
            check=False,
        )
        if r.returncode != 0:
            unavailable(f"cannot mount a read-only tmpfs: {r.stderr.strip()}")
    else:
        locked.chmod(0o500)
    try:
        assert main(_virtual(tmp_path, "--telemetry", str(locked / "t.mcap"))) == Exit.USAGE
        line = one_line(capsys.readouterr().err)
        assert "--telemetry" in line and "cannot be written" in line, line
        assert engine_starts == []
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(locked)], check=False)
        else:
            locked.chmod(0o700)


def test_a_socket_in_a_missing_directory_is_refused_before_the_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], engine_starts: list[int]
) -> None:
    argv = [
        "run",
        "--clock",
        "virtual",
        "--telemetry",
        str(tmp_path / "t.mcap"),
        "--socket",
        str(tmp_path / "missing" / "api.sock"),
    ]
    assert main(argv) == Exit.USAGE
    line = one_line(capsys.readouterr().err)
    assert str(tmp_path / "missing" / "api.sock") in line, line
    assert engine_starts == [] and not (tmp_path / "t.mcap").exists()


# ---- a full disk during the run ----------------------------------------------------------


@contextlib.contextmanager
def tiny_disk(path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` at ``path``: a disk that fills (root only)."""
    path.mkdir()
    if os.geteuid() != 0:
        unavailable("not root: cannot mount a small tmpfs")
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    if r.returncode != 0:
        unavailable(f"cannot mount a tmpfs: {r.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=False)


def test_a_disk_that_fills_stops_the_recording_not_the_run(tmp_path: Path) -> None:
    with tiny_disk(tmp_path / "disk", "1m") as disk:
        summary = tmp_path / "s.json"
        r = iaac_run(
            "--clock",
            "virtual",
            "--socket",
            "",
            "--telemetry",
            str(disk / "t.mcap"),
            "--summary",
            str(summary),
        )
        assert r.returncode == Exit.OK, r.stdout + r.stderr
        assert "Traceback" not in r.stdout + r.stderr
        assert "the telemetry stopped recording" in r.stdout
        assert "may need" in r.stdout, "the preflight warned of the disk"
        s = json.loads(summary.read_text())
        assert s["stop"]["kind"] == "completed", "the control went on to the task's end"
        tele = s["telemetry"]
        assert "No space left on device" in tele["error"]
        assert tele["samples_unrecorded"] > 0 and tele["samples_written"] > 0
        assert s["cycles"]["count"] == tele["samples_written"] + tele["samples_unrecorded"]


def test_a_summary_that_cannot_be_written_goes_to_stderr(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        unavailable("no /dev/full")
    r = iaac_run(
        "--clock",
        "virtual",
        "--socket",
        "",
        "--telemetry",
        str(tmp_path / "t.mcap"),
        "--summary",
        "/dev/full",
    )
    assert r.returncode == Exit.OK, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines[0].startswith("iaac run: the summary could not be written to /dev/full")
    assert json.loads(lines[1])["stop"]["kind"] == "completed"
    assert "Traceback" not in r.stderr


# ---- signals at any moment ---------------------------------------------------------------


def _assert_clean_signal_stop(proc: subprocess.Popen[str], tele: Path, summary: Path) -> None:
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == Exit.STOPPED, (proc.returncode, out, err)
    assert "Traceback" not in out + err
    s = json.loads(summary.read_text())
    assert s["stop"]["kind"] == "signal" and "SIGTERM" in s["stop"]["message"], s["stop"]
    assert s["exit_status"] == Exit.STOPPED
    rec = telemetry.load(tele)
    assert rec.complete and rec.stop is not None
    assert rec.stop["stop"]["kind"] == "signal"
    if rec.samples.size:
        # Once the cycle ran, the stop took it down: the last sample is a stopped one.
        assert rec["faults"][-1] & (1 << 31)


def _catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (its SigCgt mask)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(
        int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:")
    )
    return bool(mask >> (signum - 1) & 1)


def _daemon(tmp_path: Path, *argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--socket",
            "",
            "--telemetry",
            str(tmp_path / "t.mcap"),
            "--summary",
            str(tmp_path / "s.json"),
            *argv,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )


def test_a_signal_while_the_configuration_loads_is_a_clean_stop_before_the_bus(
    tmp_path: Path,
) -> None:
    from iaac.run import config

    fifo = tmp_path / "config.toml"
    os.mkfifo(fifo)
    proc = _daemon(tmp_path, "--config", str(fifo))
    # Opening the pipe returns once the daemon opened it to read its configuration: it is
    # inside the configuration's loading then, its signals already latched.
    with open(fifo, "w", encoding="utf-8") as pipe:
        proc.send_signal(signal.SIGTERM)
        pipe.write(config.DEFAULT_TOML)
    _assert_clean_signal_stop(proc, tmp_path / "t.mcap", tmp_path / "s.json")
    s = json.loads((tmp_path / "s.json").read_text())
    assert "before the bus was opened" in s["stop"]["message"]
    assert s["cycles"]["count"] == 0


@pytest.mark.parametrize("after_s", [0.5, 1.0, 2.0])
def test_a_signal_during_bring_up_enabling_or_the_run_is_a_clean_stop(
    tmp_path: Path, after_s: float
) -> None:
    proc = _daemon(tmp_path)
    # Nothing catches a signal before the interpreter runs iaac's first line (a loaded host
    # may take longer than 0.5 s to get there): from the latch on, whatever the signal meets.
    started = time.monotonic()
    wait_for(
        lambda: _catches(proc.pid, signal.SIGTERM) or proc.poll() is not None,
        60,
        "the daemon's signal latch",
    )
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(max(0.0, after_s - (time.monotonic() - started)))  # the stimulus's time
    proc.send_signal(signal.SIGTERM)
    _assert_clean_signal_stop(proc, tmp_path / "t.mcap", tmp_path / "s.json")


# ---- an internal error -------------------------------------------------------------------


def test_an_internal_error_is_one_line_and_a_logged_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from iaac.run import supervisor

    def broken(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(supervisor, "run", broken)
    argv = ["run", "--clock", "virtual", "--socket", "", "--telemetry", str(tmp_path / "t.mcap")]
    assert main(argv) == Exit.INTERNAL
    line = one_line(capsys.readouterr().err)
    log = tmp_path / "iaac-error.log"
    assert line == (
        f"iaac run: internal error: ZeroDivisionError: a bug; the traceback is in {log}"
    )
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and "ZeroDivisionError: a bug" in text


def test_an_interrupt_of_another_command_is_a_stop_on_request(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from iaac import analysis

    def interrupted(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(analysis, "analyze", interrupted)
    assert (
        main(
            [
                "analyze",
                "--m",
                "1",
                "--b",
                "300",
                "--k",
                "0",
                "--ki",
                "5",
                "--ke",
                "27000",
                "--dt",
                "1e-3",
            ]
        )
        == Exit.STOPPED
    )
    assert one_line(capsys.readouterr().err) == "iaac analyze: interrupted"


# ---- the table ---------------------------------------------------------------------------


def test_the_readme_documents_every_exit_status_as_the_table_has_it() -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    for status, name, meaning in EXIT_TABLE:
        assert f"| {status} | `{name}` | {meaning} |" in readme, (status, name)


def test_the_flags_are_suggested_and_the_version_is_told(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "--durration", "3"]) == Exit.USAGE
    assert "did you mean --duration?" in capsys.readouterr().err
    assert main(["runn"]) == Exit.USAGE
    assert "did you mean 'run'?" in capsys.readouterr().err
    assert main(["--version"]) == Exit.OK
    assert capsys.readouterr().out.startswith("iaac ")


def test_the_statuses_are_told_apart_by_the_stop(tmp_path: Path) -> None:
    started = time.monotonic()
    done = iaac_run(
        "--clock",
        "virtual",
        "--socket",
        "",
        "--telemetry",
        "",
        "--summary",
        str(tmp_path / "done.json"),
    )
    assert done.returncode == Exit.OK, done.stderr
    assert json.loads((tmp_path / "done.json").read_text())["stop"]["kind"] == "completed"
    short = iaac_run(
        "--clock",
        "virtual",
        "--socket",
        "",
        "--telemetry",
        "",
        "--duration",
        "1",
        "--summary",
        str(tmp_path / "short.json"),
    )
    assert short.returncode == Exit.STOPPED, short.stderr
    assert json.loads((tmp_path / "short.json").read_text())["stop"]["kind"] == "duration"
    assert time.monotonic() - started < 240
