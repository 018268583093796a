"""Tests of iaac.api and ``iaac ctl`` over a real Unix socket, against the supervisor running the
fake engine in real time: valid requests reach the engine, invalid ones change nothing."""

from __future__ import annotations

import json
import math
import os
import socket
import stat
from pathlib import Path
from typing import Any

import pytest

from iaac._cli.exits import Exit
from iaac.cli import main
from iaac.run import api, engine
from supervised import Running, running, wait_for


def ask(r: Running, msg: Any) -> dict[str, Any]:
    return api.request(r.socket, msg)


def sent(r: Running, kind: type) -> list[Any]:
    return [c for c in r.fake.commands_seen if isinstance(c, kind)]


def raw_exchange(path: str, payload: bytes) -> list[dict[str, Any]]:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(10)
        s.connect(path)
        s.sendall(payload)
        s.shutdown(socket.SHUT_WR)
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    return [json.loads(line) for line in data.splitlines()]


@pytest.fixture
def live(tmp_path: Path) -> Any:
    with running(tmp_path) as r:
        wait_for(
            lambda: (ask(r, {"cmd": "status"})["status"].get("phase") or 0) >= 1, 30, "contact"
        )
        yield r


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """One run for the many refused-request cases (each leaves it unchanged, which is checked)."""
    from supervised import paper_config

    cfg = paper_config("realtime")
    # A long hold, so the run outlasts the cases however slow the machine.
    approach = cfg.task.phases[0].to_dict()
    cfg = cfg.with_changes(
        {"task": {"phases": [approach, {"kind": "hold", "duration": 600.0, "fd": 5.0}]}}
    )
    with running(tmp_path_factory.mktemp("shared"), cfg) as r:
        wait_for(
            lambda: (ask(r, {"cmd": "status"})["status"].get("phase") or 0) >= 1, 30, "contact"
        )
        yield r


def test_socket_is_private_and_removed_at_the_end(live: Running) -> None:
    mode = os.stat(live.socket).st_mode
    assert stat.S_ISSOCK(mode) and stat.S_IMODE(mode) == 0o600
    assert ask(live, {"cmd": "shutdown"})["ok"]
    live.thread.join(timeout=60)
    assert live.result == [Exit.STOPPED]
    assert not Path(live.socket).exists()


def test_status(live: Running) -> None:
    r = ask(live, {"cmd": "status", "id": 7})
    assert r["ok"] and r["id"] == 7
    st = r["status"]
    assert set(engine.STATUS_KEYS) <= set(st)
    assert st["mode"] == "running" and st["phase_name"] in ("hold", "move")
    assert "z" in st["force"] and "z" in st["fd"]
    assert st["samples_written"] > 0


def test_set_force_value_reaches_the_engine(live: Running) -> None:
    r = ask(live, {"cmd": "set_force", "value": 3.0})
    assert r["ok"] and r["fd"][2] == 3.0
    wait_for(lambda: any(c.fd[2] == 3.0 for c in sent(live, engine.SetForce)), 10, "SetForce")
    r = ask(live, {"cmd": "set_force", "value": [0, 0, 4.5, 0, 0, 0]})
    assert r["ok"] and r["fd"] == [0, 0, 4.5, 0, 0, 0]
    # The engine tracks it: the recorded fd becomes 4.5 N.
    wait_for(lambda: ask(live, {"cmd": "status"})["status"]["fd"]["z"] == 4.5, 10, "fd = 4.5")


def test_set_force_profile_is_evaluated_by_the_engine(live: Running) -> None:
    prof = {"kind": "sinusoid", "offset": 5.0, "amplitude": 1.0, "frequency_hz": 0.5}
    r = ask(live, {"cmd": "set_force", "profile": prof, "axis": "z"})
    assert r["ok"] and r["profile"]["kind"] == "sinusoid"
    # One command carries the whole profile; the engine evaluates it every cycle.
    wait_for(lambda: bool(sent(live, engine.SetForceProfile)), 10, "SetForceProfile")
    (command,) = sent(live, engine.SetForceProfile)
    assert command.axis == 2 and command.profile.eval(0.5) == pytest.approx(6.0)
    # The samples' fd: the hold phase's own until the engine takes the command, then the
    # profile's, which stays within offset ± amplitude.
    seen: list[float] = []

    def varying() -> bool:
        fd = ask(live, {"cmd": "status"})["status"].get("fd", {}).get("z")
        if fd is not None and (seen or 4.0 - 1e-9 <= fd <= 6.0 + 1e-9):
            seen.append(fd)
        return len({round(v, 6) for v in seen}) > 5

    wait_for(varying, 10, "a varying fd in the samples")
    assert all(4.0 - 1e-9 <= v <= 6.0 + 1e-9 for v in seen), seen
    assert not sent(live, engine.SetForce), "no fd streamed at the heartbeat period"
    assert ask(live, {"cmd": "status"})["status"]["profile_active"]
    # A constant value ends the profile.
    assert ask(live, {"cmd": "set_force", "value": 5.0})["ok"]
    assert not ask(live, {"cmd": "status"})["status"]["profile_active"]


def test_set_gains_validated_then_applied(live: Running) -> None:
    r = ask(live, {"cmd": "set_gains", "axis": "z", "ki": 10.0, "b": 320})
    assert r["ok"] and r["gains"]["ki"] == 10.0 and r["gains"]["b"] == 320.0
    assert r["stable"] and r["ki_bound"] > 10.0
    wait_for(lambda: bool(sent(live, engine.SetGains)), 10, "SetGains")
    g = sent(live, engine.SetGains)[-1]
    assert (g.axis, g.m, g.b, g.k, g.ki) == (2, 1.0, 320.0, 0.0, 10.0)
    assert math.isinf(g.u_max) is False and g.u_max == 50.0
    assert live.sup.current_config().controller.ki[2] == 10.0


@pytest.mark.parametrize(
    ("msg", "code", "words"),
    [
        ({"cmd": "set_gains", "axis": "z", "ki": 500.0}, "unstable_gains", ["ki[2] = 500", "ki <"]),
        ({"cmd": "set_gains", "axis": "z", "ki": -1}, "invalid_value", ["ki[2] = -1", "[0, inf)"]),
        ({"cmd": "set_gains", "axis": "z", "m": 0}, "invalid_value", ["m[2] = 0", "(0, inf)"]),
        ({"cmd": "set_gains", "axis": "z", "b": "high"}, "invalid_value", ["b = 'high'"]),
        ({"cmd": "set_gains", "axis": "z", "ki": [1, 2]}, "invalid_value", ["ki"]),
        ({"cmd": "set_gains", "axis": "x", "ki": 1}, "invalid_value", ["axis = 'x'", "z"]),
        ({"cmd": "set_gains", "axis": "q", "ki": 1}, "invalid_value", ["axis = 'q'"]),
        ({"cmd": "set_gains", "ki": 1}, "bad_request", ["axis"]),
        ({"cmd": "set_gains", "axis": "z"}, "bad_request", ["at least one"]),
        ({"cmd": "set_gains", "axis": "z", "kii": 1}, "bad_request", ["'kii'"]),
        ({"cmd": "set_force", "value": 100.0}, "invalid_value", ["value = 100", "force_limit[2]"]),
        ({"cmd": "set_force", "value": [0, 0, 1, 0, 0, 9]}, "invalid_value", ["value[5] = 9"]),
        ({"cmd": "set_force", "value": [0, 0, 1]}, "invalid_value", ["3 components"]),
        ({"cmd": "set_force", "value": True}, "invalid_value", ["value = True"]),
        ({"cmd": "set_force"}, "bad_request", ["exactly one"]),
        ({"cmd": "set_force", "value": 1, "profile": 1}, "bad_request", ["exactly one"]),
        (
            {"cmd": "set_force", "profile": {"kind": "ramp", "t0": 0, "v0": 5, "slope": 1}},
            "invalid_value",
            ["profile reaches"],
        ),
        ({"cmd": "set_force", "profile": {"kind": "sinus"}}, "invalid_value", ["profile.kind"]),
        # Attacks that were accepted: a stiffness far above the sampling (the reference then jumped
        # 38 mm in one cycle), a damping no sampled analysis describes, and force profiles that
        # sampling every 10 ms found harmless (a 100 Hz sinusoid is 5 N at every sample).
        (
            {"cmd": "set_gains", "axis": "z", "k": 1e12},
            "invalid_value",
            ["k[2] = 1e+12", "k <= m/T^2", "T = 1 ms"],
        ),
        ({"cmd": "set_gains", "axis": "z", "k": 1e10}, "invalid_value", ["k[2] = 1e+10"]),
        ({"cmd": "set_gains", "axis": "z", "k": 1e20}, "invalid_value", ["k[2] = 1e+20"]),
        (
            {"cmd": "set_gains", "axis": "z", "b": 1e9},
            "invalid_value",
            ["b[2] = 1e+09", "b <= 10 m/T"],
        ),
        (
            {
                "cmd": "set_force",
                "profile": {"kind": "sinusoid", "offset": 5, "amplitude": 100, "frequency_hz": 100},
            },
            "invalid_value",
            ["reaches |fd| = 105", "force_limit[2]"],
        ),
        (
            {
                "cmd": "set_force",
                "profile": {"kind": "sinusoid", "offset": 5, "amplitude": 400, "frequency_hz": 100},
            },
            "invalid_value",
            ["reaches |fd| = 405"],
        ),
        (
            {
                "cmd": "set_force",
                "profile": {"kind": "sinusoid", "offset": 5, "amplitude": 40, "frequency_hz": 100},
            },
            "invalid_value",
            ["100 Hz component", "faster than the loop can follow", "bandwidth"],
        ),
        (
            {
                "cmd": "set_force",
                "profile": {
                    "kind": "piecewise",
                    "pieces": [
                        {"start": 0, "profile": 5},
                        {
                            "start": 2,
                            "profile": {
                                "kind": "sinusoid",
                                "offset": 5,
                                "amplitude": 60,
                                "frequency_hz": 50,
                            },
                        },
                        {"start": 2.02, "profile": 5},
                    ],
                },
            },
            "invalid_value",
            ["reaches |fd| = 65"],
        ),
        ({"cmd": "statuss"}, "unknown_command", ["did you mean 'status'"]),
        ({"cmd": "start", "now": True}, "bad_request", ["'now'"]),
        ({"nocmd": 1}, "bad_request", ["cmd is missing"]),
        ([1, 2], "bad_request", ["JSON object"]),
    ],
)
def test_bad_requests_are_refused_and_change_nothing(
    shared: Running, msg: Any, code: str, words: list[str]
) -> None:
    live = shared
    before = (
        len(live.fake.commands_seen) - len(sent(live, engine.Heartbeat)),
        live.sup.current_config(),
        live.sup._commanded_fd,
        live.sup._profile,
    )
    r = ask(live, msg)
    assert r["ok"] is False and r["error"]["code"] == code, r
    for w in words:
        assert w in r["error"]["message"], r
    after = (
        len(live.fake.commands_seen) - len(sent(live, engine.Heartbeat)),
        live.sup.current_config(),
        live.sup._commanded_fd,
        live.sup._profile,
    )
    assert after == before, "nothing reached the engine"


def test_malformed_lines_get_replies_and_the_connection_goes_on(live: Running) -> None:
    replies = raw_exchange(
        live.socket, b'{"cmd": "status"\n\n[]\n{"cmd": "status", "id": "a"}\n\xff\xfe\n'
    )
    assert [r["ok"] for r in replies] == [False, False, True, False]
    assert replies[0]["error"]["code"] == "bad_json"
    assert replies[2]["id"] == "a"
    assert replies[3]["error"]["code"] == "bad_json"
    huge = raw_exchange(live.socket, b"x" * (api.MAX_LINE + 10))
    assert huge[0]["error"]["code"] == "bad_request"
    assert ask(live, {"cmd": "status"})["ok"], "the server survives"


def test_pause_start_and_stop(live: Running) -> None:
    assert ask(live, {"cmd": "pause"})["ok"]
    # The status says so, with the phase and how far into it the task is.
    wait_for(lambda: ask(live, {"cmd": "status"})["status"]["paused"], 10, "paused")
    st = ask(live, {"cmd": "status"})["status"]
    assert st["mode"] == "paused" and st["phase_name"] in ("hold", "move"), st
    assert st["phase_elapsed"] >= 0 and 0 <= st["phase_progress"] <= 1, st
    assert ask(live, {"cmd": "start"})["ok"]
    wait_for(
        lambda: ask(live, {"cmd": "status"})["status"]["mode"] == "running", 10, "running again"
    )
    wait_for(
        lambda: bool(sent(live, engine.Start)) and bool(sent(live, engine.Pause)),
        10,
        "Pause and Start",
    )
    assert ask(live, {"cmd": "stop"})["ok"]
    live.thread.join(timeout=60)
    assert live.result == [Exit.STOPPED]
    assert live.sup.summary is not None and live.sup.summary.stop["kind"] == "commanded"


def test_ctl_client(live: Running, capsys: pytest.CaptureFixture[str]) -> None:
    s = ["ctl", "--socket", live.socket]
    assert main([*s, "status"]) == 0
    assert json.loads(capsys.readouterr().out)["status"]["mode"] == "running"
    assert main([*s, "set-force", "4"]) == 0
    assert json.loads(capsys.readouterr().out)["fd"][2] == 4.0
    assert main([*s, "set-force", "--profile", '{"kind": "constant", "value": 4.2}']) == 0
    capsys.readouterr()
    assert main([*s, "set-gains", "--axis", "z", "--ki", "8", "--u-max", "inf"]) == 0
    assert json.loads(capsys.readouterr().out)["gains"]["u_max"] == "inf"
    assert main([*s, "set-gains", "--axis", "z", "--ki", "900"]) == 1
    assert "unstable_gains" in capsys.readouterr().err
    assert main([*s, "raw", '{"cmd": "status"}']) == 0
    capsys.readouterr()
    assert main([*s, "set-force", "1", "2"]) == 2
    assert main([*s, "raw", "nope"]) == 2
    assert main([*s, "shutdown"]) == 0
    live.thread.join(timeout=60)
    capsys.readouterr()
    assert main([*s, "status"]) == 2
    assert "no daemon" in capsys.readouterr().err


class _Target:
    """A minimal target for the server tests that need no engine."""

    def status(self) -> dict[str, Any]:
        return {"mode": "ready"}


def test_stale_socket_is_replaced_and_a_live_one_refused(tmp_path: Path) -> None:
    path = str(tmp_path / "s.sock")
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(path)
    stale.close()  # the file stays, nobody listens
    with api.ControlServer(path, _Target()) as server:  # type: ignore[arg-type]
        assert api.request(path, {"cmd": "status"}) == {"ok": True, "status": {"mode": "ready"}}
        with pytest.raises(OSError, match="another iaac daemon"):
            api.ControlServer(path, _Target())  # type: ignore[arg-type]
        # A client left connected does not hold the shutdown up.
        idle = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        idle.connect(path)
        server.close()
        idle.close()
    assert not Path(path).exists()
    regular = tmp_path / "file"
    regular.write_text("x")
    with pytest.raises(OSError, match="not a socket"):
        api.ControlServer(str(regular), _Target())  # type: ignore[arg-type]


class _Recorder:
    """A ControlTarget that records every mutating call (for the property below)."""

    def __init__(self) -> None:
        from iaac.run import config

        self.cfg = config.default()
        self.calls: list[str] = []

    def status(self) -> dict[str, Any]:
        return {"mode": "running"}

    def current_config(self) -> Any:
        return self.cfg

    def current_fd(self) -> tuple[float, ...]:
        return (0.0,) * 6

    def __getattr__(self, name: str) -> Any:
        if name in ("set_force", "set_gains", "start", "pause", "stop", "shutdown"):
            return lambda *a: self.calls.append(name)
        raise AttributeError(name)


def _requests() -> Any:
    import hypothesis.strategies as st

    scalars = (
        st.none()
        | st.booleans()
        | st.integers()
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(max_size=8)
    )
    values = st.recursive(
        scalars,
        lambda inner: (
            st.lists(inner, max_size=7) | st.dictionaries(st.text(max_size=6), inner, max_size=5)
        ),
        max_leaves=12,
    )
    fields = st.sampled_from(["value", "profile", "axis", "m", "b", "k", "ki", "u_max", "id", "x"])
    return st.tuples(
        st.sampled_from([*api.COMMANDS, "nope"]), st.dictionaries(fields, values, max_size=4)
    ).map(lambda t: {**t[1], "cmd": t[0]})


def test_dispatch_never_raises_and_refusals_touch_nothing() -> None:
    from hypothesis import given, settings

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(_requests())
    def check(req: dict[str, Any]) -> None:
        target = _Recorder()
        reply = api.dispatch(json.dumps(req), target)  # type: ignore[arg-type]
        assert json.loads(api._encode(reply))["ok"] is reply["ok"]
        if not reply["ok"]:
            assert reply["error"]["code"] in api.ERROR_CODES
            assert reply["error"]["message"]
            assert target.calls == [], (req, reply)
        else:
            assert len(target.calls) <= 1

    check()
