"""Tests of who may hold and use the control socket (docs/api.md, "Where" and "Who"): the default
path's private directory, the socket owner and peer credential checks on both sides, a taken path
refused before the bus comes up, and ``iaac ctl`` under many polling clients.

The attacks need a second, unprivileged user: root creates it (``useradd``), and the peer process
(peer.py) drops to it. Without root they are skipped, and fail under ``CI=true`` (netns.py's
``unavailable``).
"""

from __future__ import annotations

import json
import os
import pwd
import shutil
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import pytest
from rich.console import Console

from fake_engine import FakeEngine
from iaac._cli.exits import Exit
from iaac.errors import RunRefused, UnsafeSocketError
from iaac.run import api, config, supervisor
from iaac.run.sockets import default_socket_path
from netns import unavailable
from supervised import paper_config, running, wait_for

PEER = str(Path(__file__).with_name("peer.py"))
PEER_USER = "iaac-test-peer"
UID = os.geteuid()


# ---- helpers -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def other_user() -> tuple[int, int]:
    """(uid, gid) of an unprivileged user other than this one, created if need be (and kept: a
    concurrent run of these tests may use it)."""
    if os.geteuid() != 0:
        unavailable("not root: cannot create a second user")
    try:
        pw = pwd.getpwnam(PEER_USER)
    except KeyError:
        useradd = shutil.which("useradd")
        if useradd is None:
            unavailable("useradd is not installed")
        r = subprocess.run(
            [
                useradd,
                "--system",
                "--user-group",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
                PEER_USER,
            ],
            check=False,
            capture_output=True,
            text=True,
        )
        try:
            pw = pwd.getpwnam(PEER_USER)
        except KeyError:
            unavailable(f"useradd {PEER_USER} failed: {r.stderr.strip()}")
    assert pw.pw_uid not in (0, UID)
    return pw.pw_uid, pw.pw_gid


@pytest.fixture
def shared() -> Iterator[Path]:
    """A directory like /tmp (world-writable, sticky) that both users reach (pytest's tmp_path is
    private to root)."""
    d = Path(tempfile.mkdtemp(prefix="iaac-socket-test-", dir="/tmp"))
    d.chmod(0o1777)
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def owned_dir(path: Path, uid: int, gid: int, mode: int = 0o700) -> Path:
    path.mkdir()
    os.chown(path, uid, gid)
    path.chmod(mode)
    return path


@contextmanager
def squatter(user: tuple[int, int], log: Path, *paths: Path) -> Iterator[None]:
    """The other user serving on ``paths`` as a fake daemon, recording in ``log`` what it gets."""
    proc = subprocess.Popen(
        [sys.executable, PEER, "--as", f"{user[0]}:{user[1]}", "squat", str(log), *map(str, paths)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=log.parent,
    )
    try:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise AssertionError(proc.communicate())
        for p in paths:
            assert os.stat(p).st_uid == user[0]
        yield
    finally:
        proc.kill()
        proc.communicate()


def iaac(
    *args: str, env: dict[str, str] | None = None, cwd: Path | None = None, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iaac", *args],
        env=env,
        cwd=cwd,
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def clean_env(**extra: str) -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if k not in ("IAAC_SOCKET", "XDG_RUNTIME_DIR", "TMPDIR")
    }
    env.update(extra)
    return env


def long_config() -> config.Config:
    """The paper's task with a ten-minute hold: the run outlasts any test."""
    cfg = paper_config("realtime")
    approach = cfg.task.phases[0].to_dict()
    return cfg.with_changes(
        {"task": {"phases": [approach, {"kind": "hold", "duration": 600.0, "fd": 5.0}]}}
    )


# ---- the default path --------------------------------------------------------------------------


@pytest.fixture
def no_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """No IAAC_SOCKET nor XDG_RUNTIME_DIR; TMPDIR is ``tmp_path`` (the fallback's base)."""
    monkeypatch.delenv("IAAC_SOCKET", raising=False)
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    return tmp_path


def test_the_default_directory_is_created_private_even_under_a_wide_umask(no_env: Path) -> None:
    d = no_env / f"iaac-{UID}"
    assert default_socket_path() == str(d / "iaac.sock")
    assert not d.exists(), "iaac ctl does not create it"
    old = os.umask(0o777)
    try:
        assert default_socket_path(create=True) == str(d / "iaac.sock")
    finally:
        os.umask(old)
    st = os.lstat(d)
    assert stat.S_ISDIR(st.st_mode) and st.st_uid == UID and stat.S_IMODE(st.st_mode) == 0o700
    assert default_socket_path(create=True) == default_socket_path() == str(d / "iaac.sock")


@pytest.mark.parametrize(
    "kind", ["mode 0755", "mode 0711", "a symbolic link", "a file", "another owner"]
)
def test_an_unsafe_default_directory_is_refused(no_env: Path, kind: str) -> None:
    d = no_env / f"iaac-{UID}"
    if kind.startswith("mode"):
        d.mkdir()
        d.chmod(int(kind.split()[1], 8))
    elif kind == "a symbolic link":
        target = no_env / "elsewhere"
        target.mkdir(mode=0o700)
        d.symlink_to(target)
    elif kind == "a file":
        d.write_text("")
    else:
        if os.geteuid() != 0:
            unavailable("not root: cannot give a directory to another user")
        d.mkdir(mode=0o700)
        os.chown(d, 54321, 54321)
    for create in (False, True):
        with pytest.raises(UnsafeSocketError) as info:
            default_socket_path(create=create)
        message = str(info.value)
        assert "\n" not in message
        assert message.startswith(f"{d} is ") and f"owned by uid {UID}" in message
        assert "mode 0700" in message and "required" in message
    if kind == "another owner":
        assert "owned by uid 54321 with mode 0700" in message


def test_xdg_runtime_dir_only_when_it_is_private(
    no_env: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fallback = str(no_env / f"iaac-{UID}" / "iaac.sock")
    xdg = no_env / "run-user"
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(xdg))
    assert default_socket_path() == fallback, "missing"
    xdg.mkdir(mode=0o700)
    xdg.chmod(0o700)
    assert default_socket_path() == str(xdg / "iaac.sock")
    xdg.chmod(0o770)
    assert default_socket_path() == fallback, "group-writable"
    xdg.chmod(0o707)
    assert default_socket_path() == fallback, "world-writable"
    xdg.chmod(0o755)
    assert default_socket_path() == str(xdg / "iaac.sock"), "readable by others is fine"
    if os.geteuid() == 0:
        os.chown(xdg, 54321, 54321)
        assert default_socket_path() == fallback, "another user's (sudo keeps XDG_RUNTIME_DIR)"
    monkeypatch.setenv("IAAC_SOCKET", "/somewhere/else.sock")
    assert default_socket_path() == "/somewhere/else.sock"


# ---- the attacks ---------------------------------------------------------------------------------


def test_a_squatted_default_socket_is_refused_by_ctl_and_run(
    other_user: tuple[int, int], shared: Path, tmp_path: Path
) -> None:
    """The other user holds both places root's default path could be: a runtime directory of its
    own that root's environment names (as sudo leaves it), and ``$TMPDIR/iaac-0`` made first.
    Root's ``iaac ctl`` sends nothing; root's ``iaac run`` refuses before its engine starts."""
    uid, gid = other_user
    xdg = owned_dir(shared / "run-user", uid, gid)
    fallback = owned_dir(shared / f"iaac-{UID}", uid, gid)
    log = xdg / "received.log"
    env = clean_env(XDG_RUNTIME_DIR=str(xdg), TMPDIR=str(shared))
    with squatter(other_user, log, xdg / "iaac.sock", fallback / "iaac.sock"):
        for request in (["status"], ["set-force", "6"]):
            r = iaac("ctl", *request, env=env)
            assert r.returncode == 2, r
            line = one_line(r.stderr)
            assert f"{fallback} is a directory owned by uid {uid}" in line
            assert f"required: a directory (not a link) owned by uid {UID}" in line
        # Named explicitly, the other user's socket is refused too.
        r = iaac("ctl", "--socket", str(xdg / "iaac.sock"), "status", env=env)
        assert r.returncode == 2, r
        assert f"{xdg / 'iaac.sock'} is owned by uid {uid}" in one_line(r.stderr)

        tele, summary = tmp_path / "run.mcap", tmp_path / "summary.json"
        started = time.monotonic()
        r = iaac(
            "run",
            "--clock",
            "virtual",
            "--duration",
            "1",
            "--telemetry",
            str(tele),
            "--summary",
            str(summary),
            env=env,
            cwd=tmp_path,
        )
        assert r.returncode == Exit.USAGE, r
        assert one_line(r.stderr).startswith(f"iaac run: {fallback} is a directory owned by")
        assert not tele.exists() and not summary.exists(), "nothing was opened nor started"
        assert time.monotonic() - started < 60
        assert log.read_bytes() == b"", "the impostor received nothing"


def test_the_client_checks_who_serves_on_the_socket(
    other_user: tuple[int, int], shared: Path
) -> None:
    """A socket file that looks right (root's) with another user listening behind it: the
    client's SO_PEERCRED check refuses before sending anything."""
    uid, gid = other_user
    d = owned_dir(shared / "d", uid, gid)
    sock, log = d / "s.sock", d / "received.log"
    with squatter(other_user, log, sock):
        os.chown(sock, 0, 0)
        with pytest.raises(UnsafeSocketError, match=f"runs as uid {uid}.*nothing was sent"):
            api.request(sock, {"cmd": "set_force", "value": 6})
        wait_for(lambda: log.read_bytes() == b"connect\n", 10, "the connection logged")
        assert log.read_bytes() == b"connect\n", "a connection, and not one byte"


def test_a_peer_of_another_uid_is_forbidden(other_user: tuple[int, int], shared: Path) -> None:
    d = shared / "daemon"
    d.mkdir()
    with running(d, long_config()) as r:
        # Reachable by anyone, so that only the credential check stands in the way.
        d.chmod(0o755)
        os.chmod(r.socket, 0o666)
        p = subprocess.run(
            [sys.executable, PEER, "--as", f"{other_user[0]}:{other_user[1]}", "ask", r.socket],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
            cwd=shared,
        )
        assert p.returncode == 0, p
        reply = json.loads(p.stdout)
        assert reply["ok"] is False and reply["error"]["code"] == "forbidden", reply
        assert f"uid {other_user[0]}" in reply["error"]["message"]
        assert "forbidden" in api.ERROR_CODES
        assert api.request(r.socket, {"cmd": "status"})["ok"], "root is still served"


def _options(tmp_path: Path, socket_path: str | None) -> supervisor.RunOptions:
    return supervisor.RunOptions(
        telemetry=str(tmp_path / "second.mcap"),
        summary=str(tmp_path / "second.json"),
        socket=socket_path,
        live=False,
        signals=False,
    )


@pytest.mark.parametrize("taken", ["a live daemon", "a file", "an unsafe directory"])
def test_a_taken_socket_path_stops_the_run_before_the_engine_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, taken: str
) -> None:
    cfg = paper_config("virtual")
    second = FakeEngine(cfg)
    console = Console(record=True, width=120)

    def refused(socket: str | None) -> str:
        sup = supervisor.Supervisor(cfg, second, _options(tmp_path, socket), console)
        with pytest.raises((RunRefused, UnsafeSocketError)) as info:
            sup.run()
        return one_line(str(info.value))

    if taken == "a live daemon":
        (tmp_path / "first").mkdir()
        with running(tmp_path / "first", long_config()) as first:
            line = refused(first.socket)
            assert api.request(first.socket, {"cmd": "status"})["ok"], "the first one goes on"
        words = f"another iaac daemon is serving on {first.socket}"
    elif taken == "a file":
        (tmp_path / "f").write_text("x")
        line = refused(str(tmp_path / "f"))
        words = f"{tmp_path / 'f'} exists and is not a socket"
        assert (tmp_path / "f").read_text() == "x"
    else:
        monkeypatch.delenv("IAAC_SOCKET", raising=False)
        monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
        monkeypatch.setenv("TMPDIR", str(tmp_path))
        (tmp_path / f"iaac-{UID}").mkdir(mode=0o755)
        (tmp_path / f"iaac-{UID}").chmod(0o755)
        line = refused(None)
        words = f"{tmp_path / f'iaac-{UID}'} is a directory owned by uid {UID}"
    assert words in line, line
    assert second._thread is None, "the engine never started"
    assert not (tmp_path / "second.mcap").exists() and not (tmp_path / "second.json").exists()


def test_iaac_run_on_a_live_daemons_socket_exits_2_before_the_bus_comes_up(tmp_path: Path) -> None:
    d = tmp_path / "first"
    d.mkdir()
    with running(d, long_config()) as first:
        tele, summary = tmp_path / "second.mcap", tmp_path / "second.json"
        r = iaac(
            "run",
            "--socket",
            first.socket,
            "--clock",
            "virtual",
            "--duration",
            "1",
            "--telemetry",
            str(tele),
            "--summary",
            str(summary),
            cwd=tmp_path,
        )
        assert r.returncode == Exit.USAGE, r
        line = one_line(r.stderr)
        assert line == (
            f"iaac run: another iaac daemon is serving on {first.socket}; allowed: "
            "a path nobody serves on (stop that daemon, or give another --socket)"
        )
        assert not tele.exists() and not summary.exists(), "its engine never started"
        assert api.request(first.socket, {"cmd": "status"})["ok"], "the first daemon goes on"


def test_ctl_is_answered_while_40_clients_poll(tmp_path: Path) -> None:
    with running(tmp_path, long_config()) as r:
        poller = subprocess.Popen(
            [sys.executable, PEER, "poll", r.socket, "40"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert poller.stdout is not None and poller.stdout.readline().strip() == "ready"

            def ctl(_: int) -> subprocess.CompletedProcess[str]:
                return iaac("ctl", "--socket", r.socket, "status")

            with ThreadPoolExecutor(4) as pool:
                results = list(pool.map(ctl, range(20)))
            out, _ = poller.communicate("", timeout=60)
        finally:
            if poller.poll() is None:
                poller.kill()
                poller.communicate()
        failed = [p.stderr.strip() for p in results if p.returncode != 0]
        assert not failed, f"{len(failed)} of 20 failed: {failed[:3]}"
        assert all(json.loads(p.stdout)["ok"] for p in results)
        counts = json.loads(out)
        assert counts["ok"] > 100, counts  # the pollers did poll


# ---- the client's connection ---------------------------------------------------------------------


class _Target:
    def status(self) -> dict[str, str]:
        return {"mode": "ready"}


def test_a_bound_server_answers_its_queue_once_it_serves(tmp_path: Path) -> None:
    path = str(tmp_path / "s.sock")
    server = api.ControlServer(path, _Target(), serve=False)  # type: ignore[arg-type]
    try:
        replies: list[dict[str, object]] = []
        early = threading.Thread(
            target=lambda: replies.append(api.request(path, {"cmd": "status"}, timeout=30))
        )
        early.start()
        wait_for(lambda: early.is_alive(), 5, "the early client")
        assert not replies
        server.serve()
        early.join(30)
        assert replies == [{"ok": True, "status": {"mode": "ready"}}]
    finally:
        server.close()
    assert not Path(path).exists()
    # Never served: closing it neither hangs nor leaves the file.
    api.ControlServer(path, _Target(), serve=False).close()  # type: ignore[arg-type]
    assert not Path(path).exists()


def test_a_dead_daemons_socket_is_reported_within_a_second(tmp_path: Path) -> None:
    path = str(tmp_path / "s.sock")
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(path)
    stale.close()
    started = time.monotonic()
    with pytest.raises(ConnectionRefusedError):
        api.request(path, {"cmd": "status"}, timeout=30)
    assert time.monotonic() - started < api.REFUSED_RETRY + 0.5
