"""The supervisor: the lifecycle of a run around an :class:`iaac.run.engine.EngineHandle`.

validate the configuration (before this class: :mod:`iaac.run.config`) → bind the control API's
socket and check every file the run writes (:mod:`iaac.run.preflight`): a path in use, unsafe
or not writable is :class:`~iaac.errors.RunRefused` before anything else → open the telemetry
file → with ``force_sensor.source = "can"``, start the CAN source
(:class:`iaac.can.CanForceSource`: the bus, its Notifier with the reader and the log, the
emulated sensor on the emulated arm) → start the engine → on a thread, drain its telemetry into
the MCAP writer (and the summary, the live status, the phase records) → on a thread of its own,
feed the engine's watchdog with heartbeats (nothing else runs there, so no request and no drain
holds them up) → on the main thread, watch the signals, the duration and the engine → serve the
control API on its own thread → on SIGINT/SIGTERM (latched from the moment the command started:
:mod:`iaac.run.signals`) a clean stop: ``Shutdown`` to the engine, which ramps the force down,
retracts, disables the drives and takes the bus down; the supervisor waits for it, drains the
last samples and flushes the telemetry → the CAN source stops → the summary (table; JSON with
``--summary``; PNG beside the telemetry) → the :class:`Outcome`, whose stop record says how it
ended (``completed``, a stop on request — ``signal``, ``duration``, ``commanded``,
``shutdown`` — or a fault). The command line turns it into an exit status
(:mod:`iaac._cli.exits`); the supervisor prints no error and picks no status.

A full disk stops the recording, never the run: the control goes on to the end of the task, the
summary counts what was not recorded and goes to stderr when its own file cannot be written.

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
import functools
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from iaac.errors import CanSourceError, EngineError, RunFailed, RunRefused
from iaac.run import config as cfg
from iaac.run import engine as eng
from iaac.run import preflight, sockets
from iaac.run.signals import SignalLatch
from iaac.run.summary import Summary, SummaryAccumulator, render, write_json
from iaac.run.telemetry import TelemetryWriter

__all__ = ["Outcome", "RunOptions", "Supervisor", "run"]


#: Seconds a stop may overrun the configuration's longest before the engine is called stuck.
STOP_MARGIN_S = 10.0


@dataclass(frozen=True)
class RunOptions:
    """How the supervisor runs (what ``iaac run``'s options give, over the configuration).

    ``telemetry``: MCAP path ("" none; None: the configuration's); ``summary``: JSON path;
    ``socket``: API socket ("" none; None: the configuration's); ``duration``: stop after this
    much bus time (s; None: the configuration's, 0 none); ``live``: live status (None: on a TTY);
    ``drain_period``: seconds between drains; ``stop_timeout``: seconds to wait for the engine
    to finish after a stop before giving up (None: the configuration's longest stop — force
    ramp, retract, the drives' timeouts — plus :data:`STOP_MARGIN_S`); ``signals``: take
    SIGINT/SIGTERM over for the run
    (``latch``: a latch the caller installed earlier, so a signal during start-up counts too);
    ``exit_status``: how the stop record maps to the command's exit status, recorded in the
    summary and the telemetry (None: not recorded); ``live_view``: serve the live view
    (:mod:`iaac.run.live`) on this address (``HOST:PORT``; None: no live view).
    """

    telemetry: str | None = None
    summary: str | None = None
    socket: str | None = None
    duration: float | None = None
    live: bool | None = None
    drain_period: float = 0.02
    stop_timeout: float | None = None
    signals: bool = True
    latch: SignalLatch | None = None
    exit_status: Callable[[dict[str, Any] | None], int] | None = None
    live_view: str | None = None


@dataclass(frozen=True)
class Outcome:
    """How a run ended: its stop record (``kind`` one of ``iaac._core.STOP_KINDS``), the
    summary, and the files written."""

    stop: dict[str, Any]
    summary: Summary
    files: dict[str, str]


class Supervisor:
    """Runs one configuration on one engine (see the module docs); also the API's target.

    Args:
        config: a validated configuration.
        engine: the engine handle (not started yet).
        options: run options.
        console: where the summary (and the live status) go.
    """

    def __init__(
        self,
        config: cfg.Config,
        engine: eng.EngineHandle,
        options: RunOptions | None = None,
        console: Any = None,
    ) -> None:
        from rich.console import Console

        self.config = config
        self._config = config
        self.engine = engine
        self.options = options or RunOptions()
        self._stop_timeout = (
            config.native.longest_stop_s + STOP_MARGIN_S
            if self.options.stop_timeout is None
            else self.options.stop_timeout
        )
        self.console = console or Console(file=sys.stdout, highlight=False)
        self._lock = threading.RLock()  # engine calls
        self._wlock = threading.RLock()  # telemetry writer calls (long: never under _lock)
        self._wake = threading.Event()
        self._drain_stop = threading.Event()
        self._heartbeat_stop = threading.Event()
        self._force_axes = config.force_axes
        self._phase_names = [p.kind for p in config.task.phases]
        self._acc = SummaryAccumulator(self._force_axes, self._phase_names, config.bus.sync)
        self._phase_starts: list[tuple[int, int]] = []  # (start_ns, phase)
        self._last_sample: NDArray[np.void] | None = None
        self._last_status: dict[str, Any] = {}
        self._commanded_fd: tuple[float, ...] | None = None
        self._profile: tuple[Any, int, int] | None = None
        self._latch = SignalLatch()
        #: Why the supervisor asked the engine to stop (signal, duration, api), if it did.
        self._requested: str | None = None
        #: The telemetry's write error (a full disk): recording stopped then, the run went on.
        self._telemetry_error: str | None = None
        self._samples_unrecorded = 0
        self._shutdown_requested = False
        self._stop_sent = False
        self._writer: TelemetryWriter | None = None
        self._live: Any = None  # iaac.run.live.LiveServer with options.live_view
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
        started the engine (None: no API); RunRefused (or UnsafeSocketError), one line, when
        its socket is taken, served by another daemon, or cannot be made."""
        sock = self._socket_path()
        if not sock:
            return None
        from iaac.run.api import ControlServer

        try:
            # Off the cycle's reserved CPUs, at the normal scheduler's priority.
            server = ControlServer(
                sock, self, serve=False, avoid_cpus=tuple(int(c) for c in self.config.cycle.cpus)
            )
        except sockets.UnsafeSocketError:
            raise
        except OSError as exc:
            raise RunRefused(str(exc)) from exc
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
        self._record(lambda w: w.event(kind, **fields))

    # ---- the telemetry file (a full disk stops the recording, never the run) ------------------

    def _record(self, write: Callable[[TelemetryWriter], object]) -> bool:
        """Calls ``write`` on the telemetry writer; False when there is none, it is closed, or
        the recording stopped. A write error (the disk full, the file system gone) stops the
        recording for the rest of the run — said once, counted in the summary — and the
        control goes on."""
        w = self._writer
        if w is None or self._telemetry_error is not None:
            return False
        with self._wlock:
            if w.closed:
                return False
            try:
                write(w)
            except OSError as exc:
                # What the writer held unflushed is lost with the recording.
                self._samples_unrecorded += w.samples_pending
                w.samples_pending = 0
                self._telemetry_error = f"{w.path}: {exc.strerror or exc}"
                self.console.print(
                    f"iaac run: warning: the telemetry stopped recording "
                    f"({self._telemetry_error}); the run goes on"
                )
                return False
        return True

    def _recording_summary(self) -> dict[str, Any]:
        """What the telemetry file holds: samples written, and those the recording lost."""
        w = self._writer
        out = {
            "file": self._telemetry_path(),
            "samples_written": w.samples_written if w is not None and w.path else 0,
            "samples_unrecorded": self._samples_unrecorded,
            "error": self._telemetry_error,
        }
        if self._live is not None:
            out["live"] = self._live.stats()
        return out

    def _close_telemetry(self, stop: dict[str, Any], summary: Summary, status: int | None) -> None:
        done = self._record(
            lambda w: w.finish(stop=stop, summary=summary.to_dict(), exit_status=status)
        )
        path = self._writer.path if self._writer is not None else None
        if done and "plot" in self.files and path is not None:
            from iaac.run.plot import plot

            try:
                plot(path, self.files["plot"])
            except OSError as exc:
                self.console.print(
                    f"iaac run: warning: the plot {self.files['plot']} could "
                    f"not be written ({exc.strerror or exc})"
                )
                del self.files["plot"]

    def _write_summary(self, summary: Summary) -> None:
        """The summary JSON at ``--summary``; when it cannot be written there (the disk
        full), on stderr instead, after one line that says so."""
        path = self.options.summary or ""
        try:
            write_json(summary, path)
        except OSError as exc:
            import json

            print(
                f"iaac run: the summary could not be written to {path} "
                f"({exc.strerror or exc}); it follows on stderr",
                file=sys.stderr,
            )
            print(json.dumps(summary.to_dict()), file=sys.stderr)

    # ---- ControlTarget (the API) ---------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        """The engine's status with the newest force on the force axes and the run's files."""
        with self._lock:
            st = dict(self.engine.status())
            sample = self._last_sample
        phase = st.get("phase")
        st["phase_name"] = (
            self._phase_names[phase]
            if isinstance(phase, int) and 0 <= phase < len(self._phase_names)
            else None
        )
        st["fault_names"] = eng.fault_names(int(st.get("faults") or 0))
        if sample is not None:
            st["force"] = {
                cfg.AXIS_NAMES[a]: float(sample["wrench_filtered"][a]) for a in self._force_axes
            }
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
            name = self._phase_names[phase] if phase < len(self._phase_names) else str(phase)
            self._record(
                functools.partial(
                    TelemetryWriter.phase, phase=phase, name=name, start_ns=int(start)
                )
            )
        if samples.size:
            w = self._writer
            if w is not None and (self._telemetry_error is not None or w.closed):
                self._samples_unrecorded += int(samples.size)
            else:  # the writer counts the block: written once flushed, else unrecorded
                self._record(lambda w: w.write(samples))
            self._acc.add(samples, self._phase_of(samples))
            self.samples += int(samples.size)
            self._last_sample = samples[-1].copy()
        else:
            self._record(lambda w: w.maybe_flush())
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

    @contextlib.contextmanager
    def _signals(self) -> Any:
        """The latch for the run: the caller's (installed before the configuration was even
        read), else one of the run's own when ``options.signals``."""
        latch = self.options.latch
        own = latch is None and self.options.signals
        self._latch = latch if latch is not None else SignalLatch()
        if own:
            self._latch.install()
        self._latch.wake(self._wake)
        try:
            yield
        finally:
            if own:
                self._latch.restore()

    # ---- the run -------------------------------------------------------------------------------

    def _preflight(self) -> None:
        """Every file the run writes can be written, and the disk holds its telemetry (a
        warning when it may not): :class:`RunRefused` before anything is opened."""
        tele = self._telemetry_path()
        if tele:
            what = "--telemetry" if self.options.telemetry is not None else "telemetry.file"
            preflight.check_writable(what, tele)
            if self.config.telemetry.png:
                preflight.check_writable(
                    "telemetry.png (the plot beside the telemetry)", Path(tele).with_suffix(".png")
                )
            est = preflight.disk_estimate(
                tele, self.config.native.longest_run_s, self.config.rate_hz
            )
            if est.short:
                self.console.print(
                    f"iaac run: warning: the telemetry may need {est.needed / 1e6:.0f} MB and "
                    f"{est.free / 1e6:.0f} MB are free where it goes ({tele}); when the disk is "
                    "full the recording stops and the run goes on"
                )
        if self.options.summary:
            preflight.check_writable("--summary", self.options.summary)
        if self.config.can:
            from iaac.can import log_path

            log = log_path(self.config.force_sensor.log, tele)
            if log:
                preflight.check_writable("force_sensor.log", log)

    def run(self) -> Outcome:
        """Runs to the end and returns how it ended.

        Raises:
            RunRefused: before anything was opened — an API socket in use or unsafe, a file the
                run would write that cannot be written, a configuration the engine refuses.
            RunFailed: the run could not be had (the CAN source, the bus's bring-up), or a
                signal came before the engine started; the telemetry file records it.
        """
        with self._signals():
            server = self._bind_api()
            try:
                self._preflight()
                self._start_live()
                self._open_telemetry()
                return self._run_engine(server)
            finally:
                self._stop_can()
                if server is not None:
                    server.close()
                self._stop_live()
                if self._writer is not None and not self._writer.closed:
                    with contextlib.suppress(OSError):
                        self._writer.finish(stop=None, summary=None, exit_status=None)

    def _open_telemetry(self) -> None:
        tele = self._telemetry_path()
        if not tele and self._live is None:
            return
        try:
            self._writer = TelemetryWriter(
                tele or None,
                flush_period=self.config.telemetry.flush_period,
                config=self.config.to_dict(),
                live=self._live,
            )
        except OSError as exc:
            raise RunRefused(
                f"telemetry file {tele!r} cannot be written: {exc.strerror or exc}"
            ) from exc
        if tele:
            self.files["telemetry"] = tele

    # ---- the live view (iaac run --live) ------------------------------------------------------

    def _start_live(self) -> None:
        """Binds the live view's server before the bus opens: RunRefused when it cannot."""
        if self.options.live_view is None:
            return
        from iaac.run.live import LiveServer, parse_address

        try:
            host, port = parse_address(self.options.live_view)
            self._live = LiveServer(host, port).start()
        except (ValueError, OSError) as exc:
            raise RunRefused(str(exc)) from exc
        self.console.print(f"iaac run: live view on {self._live.address} (Foxglove WebSocket)")

    def _stop_live(self) -> None:
        if self._live is not None:
            self._live.close()

    def _run_engine(self, server: Any) -> Outcome:
        from iaac.run.status import LiveStatus

        if self._latch.signum is not None:
            self._requested = "signal"
            return self._conclude(
                {
                    "kind": "signal",
                    "reaction": None,
                    "at_ns": None,
                    "phase": None,
                    "message": f"{self._latch.name} before the bus was opened: nothing was started",
                }
            )
        self._start_can()
        try:
            with self._lock:
                self.engine.start()
        except ValueError as exc:
            self._fail(f"the engine refused the configuration: {exc}", refused=True)
        except EngineError as exc:
            self._fail(f"the engine did not start: {exc}")
        if server is not None:
            server.serve()
        heartbeat = threading.Thread(
            target=self._heartbeat_loop, name="iaac-heartbeat", daemon=True
        )
        heartbeat.start()
        with LiveStatus(
            self._force_axes, self._phase_names, self.console, self.options.live
        ) as live:
            drain = threading.Thread(
                target=self._drain_loop, args=(live,), name="iaac-drain", daemon=True
            )
            drain.start()
            try:
                finished = self._main_loop()
            except EngineError as exc:
                # The engine ended without a run (bring-up failed): nothing moved, nothing to
                # stop; the reason goes to the telemetry file and the caller.
                self._fail(str(exc))
            except BaseException:
                # A supervisor bug must not leave the arm running: stop the engine (its
                # watchdog would, later) and wait for it before passing the error on.
                with contextlib.suppress(Exception):
                    self._send(eng.Shutdown())
                    self.engine.join(self._stop_timeout)
                raise
            finally:
                self._heartbeat_stop.set()
                heartbeat.join()
                self._drain_stop.set()
                drain.join()
                self._stop_can()
        if server is not None:
            server.close()
        return self._finish(finished)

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
                return bool(self.engine.join(self._stop_timeout))
            if self._drain_error is not None:
                raise self._drain_error
            self._watch_can()
            if self._latch.signum is not None and not self._shutdown_requested:
                self._request_stop("signal", eng.Shutdown())
                self.console.print(
                    f"iaac run: {self._latch.name}: stopping (force ramp down, "
                    "retract, drives off, bus down)"
                )
            if duration_ns and not self._stop_sent and int(st.get("time_ns") or 0) >= duration_ns:
                self._request_stop("duration", eng.Stop())
            if self._stop_sent and give_up_at is None:
                give_up_at = time.monotonic() + self._stop_timeout
            if give_up_at is not None and time.monotonic() > give_up_at:
                return False
            self._wake.wait(hb)
            self._wake.clear()

    def _request_stop(self, why: str, command: eng.Command) -> None:
        """Sends a stop or shutdown the supervisor decided on (``why``: signal, duration, api):
        the stop record's kind says so at the end."""
        with contextlib.suppress(EngineError):
            self._send(command)
        self._requested = why if self._requested is None else self._requested
        self._stop_sent = True
        if isinstance(command, eng.Shutdown):
            self._shutdown_requested = True
        if why == "signal":
            self._event("signal", signal=self._latch.name)
        else:
            self._event("shutdown" if isinstance(command, eng.Shutdown) else "stop", source=why)
        self._wake.set()

    def _stop_record(self, finished: bool) -> dict[str, Any]:
        """The engine's stop record, its kind made the supervisor's where the supervisor asked
        for the stop (a signal, the duration); an engine that did not finish is an error."""
        with self._lock:
            stop = self.engine.stop_reason()
        if not finished or stop is None:
            return {
                "kind": "error",
                "reaction": None,
                "at_ns": self._last_status.get("time_ns"),
                "phase": self._last_status.get("phase"),
                "message": (
                    f"the engine did not finish within {self._stop_timeout:g} s of the stop"
                    if not finished
                    else "the engine ended without a stop record"
                ),
            }
        stop = dict(stop)
        if self._requested in ("signal", "duration") and stop.get("kind") in (
            "commanded",
            "shutdown",
        ):
            stop["kind"] = self._requested
            stop["message"] = (
                f"{self._latch.name}: stopped by the supervisor"
                if self._requested == "signal"
                else f"stopped at the configured duration ({self._duration():g} s)"
            )
        return stop

    def _finish(self, finished: bool) -> Outcome:
        return self._conclude(self._stop_record(finished))

    def _conclude(self, stop: dict[str, Any]) -> Outcome:
        """The summary of a run that ended with ``stop``: recorded, written, shown."""
        status = self.options.exit_status(stop) if self.options.exit_status else None
        if (
            self._writer is not None
            and self._writer.path is not None
            and self.config.telemetry.png
            and self.samples
        ):
            self.files["plot"] = str(Path(self._writer.path).with_suffix(".png"))
        if self.options.summary:
            self.files["summary"] = self.options.summary
        force_sensor = None
        if self._can is not None:
            self._watch_can()
            force_sensor = {**self._can.summary(), "age_us": self._acc.force_age_us()}
        files = {k: v for k, v in self.files.items() if k != "socket"}
        self._record(lambda w: w.flush())  # the samples on the OS before they are counted
        report = getattr(self.engine, "report", None)
        guard_events = report.get("guard_events") if isinstance(report, dict) else None
        emergencies = report.get("emergencies") if isinstance(report, dict) else None
        for e in emergencies or []:
            # The devices' emergencies join the telemetry's events at their bus time.
            self._record(functools.partial(_record_emergency, e))
        engine_stats = report.get("stats") if isinstance(report, dict) else None
        summary = self._acc.result(
            stop,
            files,
            status,
            force_sensor,
            telemetry=self._recording_summary(),
            guard_events=guard_events,
            emergencies=emergencies,
            emergency_count=report.get("emergency_count") if isinstance(report, dict) else None,
            engine_stats=engine_stats,
        )
        self.summary = summary
        self._close_telemetry(stop, summary, status)
        if self.options.summary:
            self._write_summary(summary)
        render(summary, self.console)
        return Outcome(stop, summary, files)

    # ---- the CAN force source ------------------------------------------------------------------

    def _start_can(self) -> None:
        """Starts the CAN source (before the engine, so that samples flow when the cycle
        begins); RunFailed (recorded) when it cannot be."""
        fs = self.config.force_sensor
        if not self.config.can:
            return
        from iaac.can import CanForceSource, log_path

        publish = getattr(self.engine, "publish_force", None)
        if publish is None:
            self._fail(
                'force_sensor.source = "can" needs an engine that takes published '
                "samples (publish_force); this one does not",
                refused=True,
            )
        log = log_path(fs.log, self._telemetry_path())
        world = self.engine if self.config.emulated else None
        try:
            self._can = CanForceSource(fs, publish, world, log).start()
        except CanSourceError as exc:
            self._fail(str(exc))
        if log:
            self.files["can_log"] = log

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
            self._event(
                "can_bad_frames",
                bad={k: v for k, v in st.bad.items() if v},
                frames=st.frames,
                link_fault=st.link_fault,
            )
        if st.link_fault and not self._can_fault_told:
            self._can_fault_told = True
            self.console.print(
                f"iaac run: CAN force sensor: more than {self.config.force_sensor.max_bad_frames}"
                f" bad frames in a row (the last: {st.link_fault_kind}): sensor fault"
            )

    def _fail(self, message: str, refused: bool = False) -> NoReturn:
        """Records ``message`` as the run's stop in the telemetry and raises it: RunRefused
        when nothing was started (``refused``), else RunFailed."""
        if self._writer is not None and not self._writer.closed:
            with contextlib.suppress(OSError):
                self._writer.finish(
                    stop={
                        "kind": "error",
                        "message": message,
                        "reaction": None,
                        "at_ns": None,
                        "phase": None,
                    },
                    exit_status=None,
                )
        raise (RunRefused if refused else RunFailed)(message)


def _record_emergency(e: dict[str, Any], w: TelemetryWriter) -> None:
    """One emergency of the engine's report as a telemetry event at its bus time."""
    w.event("emergency", e["at_ns"], **{k: v for k, v in e.items() if k != "at_ns"})


def run(
    config: cfg.Config,
    options: RunOptions | None = None,
    engine_factory: Callable[[cfg.Config], eng.EngineHandle] = eng.open_engine,
    console: Any = None,
) -> Outcome:
    """Opens the engine for ``config`` and supervises it; how the run ended.

    ``engine_factory`` defaults to :func:`iaac.run.engine.open_engine` (the native engine).

    Raises:
        EngineUnavailable: this build has no engine; nothing was started.
        RunRefused: the engine refuses the configuration, or (see :meth:`Supervisor.run`)
            something the run needs is not there; nothing was started.
        RunFailed: see :meth:`Supervisor.run`.
    """
    try:
        engine = engine_factory(config)
    except ValueError as exc:
        raise RunRefused(f"the engine refused the configuration: {exc}") from exc
    return Supervisor(config, engine, options, console).run()
