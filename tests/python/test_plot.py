"""``iaac plot FILE``: a recording re-plotted (the run's own PNG is this plot): f against fd, the
error, ex and xr, the surface, the cycle's timing; phase labels that do not overlap, legends
off the data; bad input refused in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from mcap.reader import make_reader

from fake_engine import SAMPLE_DTYPE
from iaac.cli import main
from iaac.run import config, plot, telemetry
from iaac.run.telemetry import TelemetryWriter


def recording(path: Path, phases: list[tuple[int, int]]) -> Path:
    """A recording of the default configuration whose samples run through ``phases``
    (phase index, sample count), 1 kHz."""
    n = sum(c for _, c in phases)
    s = np.zeros(n, dtype=SAMPLE_DTYPE)
    s["cycle"] = np.arange(n)
    s["time_ns"] = s["cycle"] * 1_000_000
    s["wake_ns"] = s["time_ns"] + 20_000
    s["busy_ns"] = 9_000
    s["phase"] = np.concatenate([np.full(c, p) for p, c in phases])
    s["fd"][:, 2] = 5.0
    s["wrench_filtered"][:, 2] = 5.0 + 0.1 * np.sin(s["cycle"] * 0.01)
    s["q"] = np.radians([0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0])
    s["xr"][:, 2] = 0.06
    s["xd"][:, 2] = 0.06
    s["force_age_ns"] = 2**64 - 1
    with TelemetryWriter(path, config=config.default().to_dict(), start_unix_ns=10**18) as w:
        w.write(s)
    return path


def test_iaac_plot_writes_the_runs_plot_with_labels_that_do_not_overlap(tmp_path: Path) -> None:
    # Two phases of 10 ms between long ones: their labels would sit on each other in one row.
    src = recording(tmp_path / "run.mcap", [(-1, 300), (0, 2000), (1, 10), (2, 10), (3, 400)])
    out = tmp_path / "again.png"
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "plot", str(src), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert r.stdout.startswith(f"{out}: 2720 samples")

    fig = plot.figure(telemetry.load(src))
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    strip, force, err, off, pos, timing = fig.axes
    labels = [t.get_text() for t in strip.texts]
    assert labels == ["0 approach", "1 hold", "2 move", "done"]
    boxes = [t.get_window_extent(renderer) for t in strip.texts]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), "phase labels overlap"
    # The panels a user reads: f against fd, the error, ex, the position with the surface,
    # the timing; every legend right of its panel, off the data.
    assert [ax.get_ylabel() for ax in (force, err, off, pos, timing)] == [
        "force (N)",
        "error (N)",
        "ex (mm)",
        "z (mm)",
        "cycle (µs)",
    ]
    names = {line.get_label() for line in pos.get_lines()}
    assert {"xr z", "xd z", "tool tip (measured q)", "surface under the tip"} <= names
    assert {line.get_label() for line in force.get_lines()} == {
        "fzd (desired)",
        "fz (filtered, task frame)",
    }
    for ax in (force, err, off, pos, timing):
        legend = ax.get_legend()
        assert legend is not None
        assert legend.get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x1


@pytest.mark.parametrize(
    "content, said",
    [
        (b"not an mcap file\n", "is not a telemetry recording"),
        (b"\x89MCAP0\r\n" + bytes(range(256)) * 4, "has no telemetry samples"),
        (None, "cannot be read"),
    ],
)
def test_iaac_plot_refuses_what_is_not_a_recording_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None, said: str
) -> None:
    src = tmp_path / "bad.mcap"
    if content is not None:
        src.write_bytes(content)
    assert main(["plot", str(src)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"FILE = {str(src)!r}" in err[0] and said in err[0], err
    assert not src.with_suffix(".png").exists()


def test_iaac_plot_refuses_an_out_it_cannot_write_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = recording(tmp_path / "run.mcap", [(0, 200)])
    out = tmp_path / "no-such-dir" / "p.png"
    assert main(["plot", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--out = {str(out)!r} cannot be written" in err[0], err


def test_a_damaged_chunk_is_a_one_line_refusal_not_a_traceback(tmp_path: Path) -> None:
    """A damaged sector inside a chunk's zstd data: zstd either refuses the chunk (the reading
    ends there: the plot of what came before, said to be cut short) or decompresses damaged
    bytes (the sample's layout check refuses the file in one line naming FILE). Which one
    depends on where in zstd's stream the damage falls; neither is a traceback."""
    src = recording(tmp_path / "run.mcap", [(0, 3000)])
    with open(src, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[3]  # of six, 0.5 s each
    data = bytearray(src.read_bytes())
    at = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[at : at + 64] = bytes(64)  # a damaged sector inside the fourth chunk's zstd data
    src.write_bytes(bytes(data))
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "plot", str(src)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert "Traceback" not in r.stdout + r.stderr
    if r.returncode == 0:
        assert "(the recording was cut short)" in r.stdout, r.stdout
        kept = int(r.stdout.split(": ", 1)[1].split(" samples", 1)[0])
        assert 0 < kept <= 1500, "what came before the damaged chunk, no more"
        return
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"FILE = {str(src)!r}" in lines[0], r.stderr
    assert "not in this writer's layout" in lines[0]
