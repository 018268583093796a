"""The supervisor: the lifecycle of a run around an :class:`iaac.run.engine.EngineHandle`.

validate the configuration (before this class: :mod:`iaac.run.config`) → bind the control API's
socket (a path in use or unsafe: exit 2 before anything else) → open the telemetry file →
with ``force_sensor.source = "can"``, start the CAN source (:class:`iaac.can.CanForceSource`:
the bus, its Notifier with the reader and the log, the emulated sensor on the emulated arm) →
start the engine → on a thread, drain its telemetry into the MCAP writer (and the summary, the
live status, the phase records) → on a thread of its own, feed the engine's watchdog with
heartbeats (nothing else runs there, so no request and no drain holds them up) → on the main
thread, watch the signals, the duration and the engine → serve the control API on its own
thread → on SIGINT/SIGTERM a clean stop: ``Shutdown`` to the engine, which ramps the force down,
retracts, disables the drives and takes the bus down; the supervisor waits for it, drains the last
samples and flushes the telemetry → the CAN source stops → the summary (table; JSON with
``--summary``; PNG beside the telemetry) → the exit status: 0 done, 3 stopped by a fault (2, bad
configuration or usage, is decided before the bus comes up; 1 when the engine cannot be had
at all).

Every call into the engine goes through one lock (the handle is used from the drain thread, the
main thread and the API thread), and every call into the telemetry writer through another, so that
encoding a large block of samples never holds up a heartbeat. The heartbeat, the CAN reader's
``publish_force`` and the emulated sensor's ``world_wrench`` bypass that lock: the engine's
``send`` is thread-safe and short, the other two wait-free in the binding, and neither a
heartbeat nor a sample may wait behind a drain. A force profile set through the API is evaluated
by the engine itself, every cycle.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iaac.errors import CanSourceError, EngineError, EngineUnavailable
from iaac.run import config as cfg
from iaac.run import engine as eng
from iaac.run import sockets
from iaac.run.summary import Summary, SummaryAccumulator, render, write_json
from iaac.run.telemetry import TelemetryWriter

__all__ = [
    "EXIT_CANNOT_RUN",
    "EXIT_CONFIG",
    "EXIT_DONE",
    "EXIT_FAULT",
    "RunOptions",
    "Supervisor",
    "run",
]

#: Exit status: the run ended without a fault.
EXIT_DONE = 0
#: Exit status: the engine could not be had (no binding) — nothing moved.
EXIT_CANNOT_RUN = 1
#: Exit status: bad configuration or usage.
EXIT_CONFIG = 2
#: Exit status: stopped by a fault (or the engine failed).
EXIT_FAULT = 3


@dataclass(frozen=True)
class RunOptions:
    """How the supervisor runs (what ``iaac run``'s options give, over the configuration).

    ``telemetry``: MCAP path ("" none; None: the configuration's); ``summary``: JSON path;
    ``socket``: API socket ("" none; None: the configuration's); ``duration``: stop after this
    much bus time (s; None: the configuration's, 0 none); ``live``: live status (None: on a TTY);
    ``drain_period``: seconds between drains; ``stop_timeout``: seconds to wait for the engine
    to finish after a stop before giving up; ``signals``: install SIGINT/SIGTERM handlers.
    """

    telemetry: str | None = None
    summary: str | None = None
    socket: str | None = None
    duration: float | None = None
    live: bool | None = None
    drain_period: float = 0.02
    stop_timeout: float = 30.0
    signals: bool = True


class Supervisor:
    """Runs one configuration on one engine (see the module docs); also the API's target.

    Args:
        config: a validated configuration.
        engine: the engine handle (not started yet).
        options: run options.
        console: where the summary (and the live status) go.
    """

    def __init__(self, config: cfg.Config, engine: eng.EngineHandle,
                 options: RunOptions | None = None, console: Any = None) -> None:
        from rich.console import Console

        self.config = config
        self._config = config
        self.engine = engine
        self.options = options or RunOptions()
        self.console = console or Console(file=sys.stdout, highlight=False)
        self._lock = threading.RLock()  # engine calls
        self._wlock = threading.RLock()  # telemetry writer calls (long: never under _lock)
        self._wake = threading.Event()
        self._drain_stop = threading.Event()
        self._heartbeat_stop = threading.Event()
        self._force_axes = config.force_axes
        self._phase_names = [p.kind for p in config.task.phases]
        self._acc = SummaryAccumulator(self._force_axes, self._phase_names)
        self._phase_starts: list[tuple[int, int]] = []  # (start_ns, phase)
        self._last_sample: NDArray[np.void] | None = None
        self._last_status: dict[str, Any] = {}
        self._commanded_fd: tuple[float, ...] | None = None
        self._profile: tuple[Any, int, int] | None = None
        self._signal: int | None = None
        self._shutdown_requested = False
        self._stop_sent = False
        self._writer: TelemetryWriter | None = None
        self._drain_error: BaseException | None = None
        self._can: Any = None  # iaac.can.CanForceSource with force_sensor.source = "can"
        self._can_bad_seen = 0
        self._can_fault_told = False
        self.summary: Summary | None = None
        self.files: dict[str, str] = {}
        #: Samples drained so far.
        self.samples = 0

    # ---- paths ---------------------------------------------------------------------------------

    def _telemetry_path(self) -> str | None:
        p = self.options.telemetry
        p = self.config.telemetry.file if p is None else p
        return p or None

    def _socket_path(self) -> str | None:
        if self.options.socket is not None:
            return self.options.socket or None
        return sockets.socket_path(self.config.api.socket)

    def _bind_api(self) -> Any:
        """The API's server, bound and listening but not answering until :meth:`run` has
        started the engine (None: no API); OSError, one line, when its socket is taken."""
        sock = self._socket_path()
        if not sock:
            return None
        from iaac.run.api import ControlServer

        server = ControlServer(sock, self, serve=False)
        self.files["socket"] = sock
        return server

    def _duration(self) -> float:
        d = self.options.duration
        return self.config.cycle.duration if d is None else d

    # ---- engine calls (one lock) ---------------------------------------------------------------

    def _send(self, command: eng.Command) -> None:
        with self._lock:
            self.engine.send(command)

    def _event(self, kind: str, **fields: Any) -> None:
        w = self._writer
        if w is not None:
            with self._wlock:
                if not w.closed:
                    w.event(kind, **fields)

    # ---- ControlTarget (the API) ---------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """The engine's status with the newest force on the force axes and the run's files."""
        with self._lock:
            st = dict(self.engine.status())
            sample = self._last_sample
        phase = st.get("phase")
        st["phase_name"] = (self._phase_names[phase] if isinstance(phase, int)
                            and 0 <= phase < len(self._phase_names) else None)
        st["fault_names"] = eng.fault_names(int(st.get("faults") or 0))
        if sample is not None:
            st["force"] = {cfg.AXIS_NAMES[a]: float(sample["wrench_filtered"][a])
                           for a in self._force_axes}
            st["fd"] = {cfg.AXIS_NAMES[a]: float(sample["fd"][a]) for a in self._force_axes}
        st["profile_active"] = self._profile is not None
        st["telemetry"] = self._telemetry_path()
        st["samples_written"] = self._writer.samples_written if self._writer else 0
        return st

    def current_config(self) -> cfg.Config:
        """The configuration in force now (its gains as changed by ``set_gains``)."""
        return self._config

    def current_fd(self) -> tuple[float, ...]:
        """The desired wrench commanded now (the last set, else the newest sample's)."""
        if self._commanded_fd is not None:
            return self._commanded_fd
        sample = self._last_sample
        if sample is not None:
            return tuple(float(v) for v in sample["fd"])
        return (0.0,) * 6

    def set_force(self, fd: tuple[float, ...] | None, profile: Any, axis: int) -> None:
        """A constant wrench now, or a profile on ``axis`` from now on (``SetForceProfile``:
        the engine evaluates it every cycle)."""
        if fd is not None:
            self._send(eng.SetForce(fd))
            self._profile = None
            self._commanded_fd = fd
            self._event("set_force", fd=list(fd))
            return
        import json

        from iaac import Profile

        t0 = int(self._last_status.get("time_ns") or 0)
        self._send(eng.SetForceProfile(axis, Profile.from_spec(json.dumps(profile))))
        # What the engine commands from now on shows in its samples.
        self._commanded_fd = None
        self._profile = (profile, axis, t0)
        self._event("set_force", profile=profile, axis=cfg.AXIS_NAMES[axis])

    def set_gains(self, config: cfg.Config, axis: int) -> None:
        """Sends the new gains of ``axis`` (already validated) and keeps the configuration."""
        g = config.gains(axis)
        self._send(eng.SetGains(axis, g["m"], g["b"], g["k"], g["ki"], g["u_max"]))
        self._config = config
        self._event("set_gains", axis=cfg.AXIS_NAMES[axis], gains=g)

    def start(self) -> None:
        """Start or resume the task."""
        self._send(eng.Start())
        self._event("start")

    def pause(self) -> None:
        """Pause the task."""
        self._send(eng.Pause())
        self._event("pause")

    def stop(self) -> None:
        """Stop the task: the engine ramps the force down and retracts, then the run ends."""
        self._send(eng.Stop())
        self._stop_sent = True
        self._event("stop", source="api")
        self._wake.set()

    def shutdown(self) -> None:
        """Stop and end the run."""
        self._send(eng.Shutdown())
        self._shutdown_requested = True
        self._stop_sent = True
        self._event("shutdown", source="api")
        self._wake.set()

    # ---- the drain thread ----------------------------------------------------------------------

    def _phase_of(self, samples: NDArray[np.void]) -> NDArray[np.int64]:
        if "phase" in (samples.dtype.names or ()):
            return samples["phase"].astype(np.int64)
        out = np.full(samples.size, -1, dtype=np.int64)
        t = samples["time_ns"]
        for start, phase in self._phase_starts:
            out[t >= start] = phase
        return out

    def _drain_once(self, live: Any) -> int:
        with self._lock:
            samples = self.engine.drain()
            status = dict(self.engine.status())
        self._last_status = status
        for phase, start in enumerate(status.get("phase_starts_ns") or ()):
            if phase < len(self._phase_starts):
                continue
            self._phase_starts.append((int(start), phase))
            if self._writer is not None:
                name = (self._phase_names[phase] if phase < len(self._phase_names)
                        else str(phase))
                with self._wlock:
                    self._writer.phase(phase, name, int(start))
        if samples.size:
            if self._writer is not None:
                with self._wlock:
                    self._writer.write(samples)
            self._acc.add(samples, self._phase_of(samples))
            self.samples += int(samples.size)
            self._last_sample = samples[-1].copy()
        elif self._writer is not None:
            with self._wlock:
                self._writer.maybe_flush()
        live.update(status, self._last_sample)
        return int(samples.size)

    def _drain_loop(self, live: Any) -> None:
        try:
            while not self._drain_stop.is_set():
                self._drain_once(live)
                self._drain_stop.wait(self.options.drain_period)
            # The engine has ended: take everything left.
            while self._drain_once(live):
                pass
        except BaseException as exc:  # noqa: BLE001 — reported by the main thread
            self._drain_error = exc
            self._wake.set()

    # ---- signals -------------------------------------------------------------------------------

    def _on_signal(self, signum: int, frame: object) -> None:
        self._signal = signum
        self._wake.set()

    @contextlib.contextmanager
    def _signals(self) -> Any:
        if not (self.options.signals and threading.current_thread() is threading.main_thread()):
            yield
            return
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    # ---- the run -------------------------------------------------------------------------------

    def run(self) -> int:
        """Runs to the end; returns the exit status (0 done, 2 the API socket is in use or
        unsafe — said before anything is opened or started —, 3 fault)."""
        from iaac.run.status import LiveStatus

        try:
            server = self._bind_api()
        except OSError as exc:
            print(f"iaac run: {exc}", file=sys.stderr)
            return EXIT_CONFIG
        tele = self._telemetry_path()
        try:
            if tele:
                self._writer = TelemetryWriter(
                    tele, flush_period=self.config.telemetry.flush_period,
                    config=self.config.to_dict())
                self.files["telemetry"] = tele
            with self._signals():
                if not self._start_can():
                    return EXIT_FAULT
                try:
                    with self._lock:
                        self.engine.start()
                except ValueError as exc:
                    self._fail(f"the engine refused the configuration: {exc}")
                    return EXIT_CONFIG
                except EngineError as exc:
                    self._fail(f"the engine did not start: {exc}")
                    return EXIT_FAULT
                if server is not None:
                    server.serve()
                heartbeat = threading.Thread(target=self._heartbeat_loop, name="iaac-heartbeat",
                                             daemon=True)
                heartbeat.start()
                with LiveStatus(self._force_axes, self._phase_names, self.console,
                                self.options.live) as live:
                    drain = threading.Thread(target=self._drain_loop, args=(live,),
                                             name="iaac-drain", daemon=True)
                    drain.start()
                    try:
                        finished = self._main_loop()
                    except EngineError as exc:
                        # The engine ended without a run (bring-up failed): nothing moved,
                        # nothing to stop; the reason goes to stderr and the telemetry file.
                        self._fail(str(exc))
                        return EXIT_FAULT
                    except BaseException:
                        # A supervisor bug must not leave the arm running: stop the engine
                        # (its watchdog would, later) and wait for it before re-raising.
                        with contextlib.suppress(Exception):
                            self._send(eng.Shutdown())
                            self.engine.join(self.options.stop_timeout)
                        raise
                    finally:
                        self._heartbeat_stop.set()
                        heartbeat.join()
                        self._drain_stop.set()
                        drain.join()
                        self._stop_can()
            if server is not None:
                server.close()
                server = None
            return self._finish(finished)
        finally:
            self._stop_can()
            if server is not None:
                server.close()
            if self._writer is not None and not self._writer.closed:
                self._writer.finish(stop=None, summary=None, exit_status=None)

    def _heartbeat_loop(self) -> None:
        """Feeds the engine's watchdog every heartbeat period until the run ends; nothing else
        runs on this thread, and it takes none of the supervisor's locks."""
        period = self.config.api.heartbeat_period
        seq = 0
        while True:
            seq += 1
            with contextlib.suppress(EngineError):
                self.engine.send(eng.Heartbeat(seq))
            if self._heartbeat_stop.wait(period):
                return

    def _main_loop(self) -> bool:
        """Signals, duration, the CAN source; returns whether the engine finished."""
        hb = self.config.api.heartbeat_period
        duration_ns = int(self._duration() * 1e9)
        give_up_at: float | None = None
        while True:
            with self._lock:
                st = self.engine.status()
            if st.get("finished"):
                return bool(self.engine.join(self.options.stop_timeout))
            if self._drain_error is not None:
                raise self._drain_error
            self._watch_can()
            if self._signal is not None and not self._shutdown_requested:
                name = signal.Signals(self._signal).name
                self._event("signal", signal=name)
                self.console.print(f"iaac run: {name}: stopping (force ramp down, retract, "
                                   "drives off, bus down)")
                with contextlib.suppress(EngineError):
                    self._send(eng.Shutdown())
                self._shutdown_requested = self._stop_sent = True
            if duration_ns and not self._stop_sent and int(st.get("time_ns") or 0) >= duration_ns:
                with contextlib.suppress(EngineError):
                    self._send(eng.Stop())
                self._stop_sent = True
                self._event("stop", source="duration")
            if self._stop_sent and give_up_at is None:
                give_up_at = time.monotonic() + self.options.stop_timeout
            if give_up_at is not None and time.monotonic() > give_up_at:
                return False
            self._wake.wait(hb)
            self._wake.clear()

    def _finish(self, finished: bool) -> int:
        with self._lock:
            stop = self.engine.stop_reason()
        if not finished:
            stop = {"kind": "error", "reaction": None, "at_ns": self._last_status.get("time_ns"),
                    "phase": self._last_status.get("phase"),
                    "message": f"the engine did not finish within {self.options.stop_timeout:g} s "
                               "of the stop"}
        status = EXIT_FAULT if eng.is_fault(stop) else EXIT_DONE
        if self._writer is not None and self.config.telemetry.png and self.samples:
            self.files["plot"] = str(Path(self._writer.path).with_suffix(".png"))
        if self.options.summary:
            self.files["summary"] = self.options.summary
        force_sensor = None
        if self._can is not None:
            self._watch_can()
            force_sensor = {**self._can.summary(), "age_us": self._acc.force_age_us()}
        summary = self._acc.result(stop, {k: v for k, v in self.files.items() if k != "socket"},
                                   status, force_sensor)
        self.summary = summary
        if self._writer is not None:
            self._writer.finish(stop=stop, summary=summary.to_dict(), exit_status=status)
            if "plot" in self.files:
                from iaac.run.telemetry import plot

                plot(self._writer.path, self.files["plot"])
        if self.options.summary:
            write_json(summary, self.options.summary)
        render(summary, self.console)
        return status

    # ---- the CAN force source ------------------------------------------------------------------

    def _start_can(self) -> bool:
        """Starts the CAN source (before the engine, so that samples flow when the cycle
        begins); False (reported) when it cannot be."""
        fs = self.config.force_sensor
        if not self.config.can:
            return True
        from iaac.can import CanForceSource, log_path

        publish = getattr(self.engine, "publish_force", None)
        if publish is None:
            self._fail('force_sensor.source = "can" needs an engine that takes published '
                       "samples (publish_force); this one does not")
            return False
        log = log_path(fs.log, self._telemetry_path())
        world = self.engine if self.config.emulated else None
        try:
            self._can = CanForceSource(fs, publish, world, log).start()
        except CanSourceError as exc:
            self._fail(str(exc))
            return False
        if log:
            self.files["can_log"] = log
        return True

    def _stop_can(self) -> None:
        if self._can is not None:
            self._can.stop()

    def _watch_can(self) -> None:
        """Bad frames reach the telemetry's events as they are counted; a latched link fault is
        said once."""
        if self._can is None:
            return
        st = self._can.reader.stats()
        if st.bad_total != self._can_bad_seen:
            self._can_bad_seen = st.bad_total
            self._event("can_bad_frames", bad={k: v for k, v in st.bad.items() if v},
                        frames=st.frames, link_fault=st.link_fault)
        if st.link_fault and not self._can_fault_told:
            self._can_fault_told = True
            self.console.print(
                f"iaac run: CAN force sensor: more than {self.config.force_sensor.max_bad_frames}"
                f" bad frames in a row (the last: {st.link_fault_kind}): sensor fault")

    def _fail(self, message: str) -> None:
        print(f"iaac run: {message}", file=sys.stderr)
        if self._writer is not None:
            self._writer.finish(stop={"kind": "error", "message": message, "reaction": None,
                                      "at_ns": None, "phase": None}, exit_status=None)


def run(config: cfg.Config, options: RunOptions | None = None,
        engine_factory: Callable[[cfg.Config], eng.EngineHandle] = eng.open_engine,
        console: Any = None) -> int:
    """Opens the engine for ``config`` and supervises it; the exit status.

    ``engine_factory`` defaults to :func:`iaac.run.engine.open_engine` (the native engine); a missing
    binding is reported and gives :data:`EXIT_CANNOT_RUN` without anything started.
    """
    try:
        engine = engine_factory(config)
    except EngineUnavailable as exc:
        print(f"iaac run: {exc}", file=sys.stderr)
        return EXIT_CANNOT_RUN
    except ValueError as exc:
        print(f"iaac run: the engine refused the configuration: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    return Supervisor(config, engine, options, console).run()
