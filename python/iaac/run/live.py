"""The live view of a run: the Foxglove WebSocket protocol (``foxglove.websocket.v1``) served
by ``iaac run --live [ADDR]`` (localhost by default), with the recording's channels.

The telemetry writer hands every message to :meth:`LiveServer.publish` as it records it; the
server sends them to the clients that subscribed. What a browser does not need at the cycle's
rate is decimated: ``/iaac/telemetry`` goes out at :data:`DEFAULT_RATES_HZ` (100 Hz), ``/tf`` and
``/iaac/scene`` come decimated from the writer (30 Hz); the one-shot topics (configuration,
URDF, surface) are kept and sent to each client when it subscribes.

Nothing here waits on a client: :meth:`publish` appends to an inbox and returns (the drain
thread's cost is a deque append); the server's own thread (an asyncio loop) moves messages
into one bounded queue per client and sends from there. A client slower than the run loses the
oldest messages of its queue — dropped and counted (:meth:`LiveServer.stats`, the run's summary,
and a status message to that client) — and the run goes on at its pace.

Why a server of our own over ``websockets`` rather than the Foxglove SDK's: the SDK's server
drops a slow client's oldest messages too, but silently — no count reaches Python — and the run
has to say what its live view lost.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

__all__ = ["DEFAULT_PORT", "DEFAULT_RATES_HZ", "SUBPROTOCOL", "LiveServer", "parse_address"]

#: The WebSocket subprotocol.
SUBPROTOCOL = "foxglove.websocket.v1"
#: The port Foxglove's "Open connection" proposes.
DEFAULT_PORT = 8765
#: Live rate of the channels decimated here, Hz.
DEFAULT_RATES_HZ: dict[str, float] = {"telemetry": 100.0}
#: Channels whose last message every new subscriber gets (recorded once, at the start).
LATCHED = ("config", "robot_description", "surface")

_OP_MESSAGE_DATA = 1


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or ``HOST`` → (host, port); ValueError (one line)
    for anything else. The default host is 127.0.0.1, the default port 8765."""
    raw = text.strip()
    host, port_text = "127.0.0.1", str(DEFAULT_PORT)
    if raw.startswith("["):  # [::1]:8765
        end = raw.find("]")
        if end < 0:
            raise ValueError(
                f"--live = {text!r} is not an address; allowed: HOST:PORT, "
                ":PORT or PORT (e.g. 127.0.0.1:8765)"
            )
        host = raw[1:end]
        rest = raw[end + 1 :]
        if rest:
            if not rest.startswith(":"):
                raise ValueError(
                    f"--live = {text!r} is not an address; allowed: HOST:PORT, :PORT or PORT"
                )
            port_text = rest[1:]
    elif raw.isdigit():
        port_text = raw
    elif ":" in raw:
        h, _, port_text = raw.rpartition(":")
        host = h or host
    elif raw:
        host = raw
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(
            f"--live = {text!r}: port {port_text!r} is out of range; allowed: "
            "0 to 65535 (0: any free port)"
        )
    return host, int(port_text)


@dataclass
class _Channel:
    id: int
    key: str
    info: dict[str, Any]
    period_ns: int = 0
    bucket: int = -1
    latched: list[tuple[int, bytes]] = field(default_factory=list)


class _Client:
    def __init__(self, ws: Any, backlog: int) -> None:
        self.ws = ws
        self.queue: deque[bytes] = deque()
        self.backlog = backlog
        self.ready = asyncio.Event()
        self.subs: dict[int, int] = {}  # channel id -> subscription id
        self.dropped = 0
        self.sent = 0
        self._told = 0.0

    def put(self, frame: bytes) -> None:
        if len(self.queue) >= self.backlog:
            self.queue.popleft()
            self.dropped += 1
        self.queue.append(frame)
        self.ready.set()


class LiveServer:
    """A Foxglove WebSocket server on ``host:port`` fed by :meth:`publish` (the telemetry
    writer's :class:`~iaac.run.telemetry.LiveSink`).

    Args:
        host, port: where to listen (port 0: any free port; :attr:`port` says which).
        rates_hz: live rate of the channels to decimate here, by channel key.
        backlog: messages queued per client before its oldest are dropped.
        inbox: messages waiting for the server's thread before new ones are dropped.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        *,
        rates_hz: dict[str, float] | None = None,
        backlog: int = 2048,
        inbox: int = 100_000,
    ) -> None:
        self.host = host
        self.port = port
        self._rates = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self._backlog = backlog
        self._inbox: deque[tuple[_Channel, list[tuple[int, bytes]]]] = deque()
        self._inbox_max = inbox
        self._channels: dict[str, _Channel] = {}
        self._clients: set[_Client] = set()
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._server: Any = None
        self._wake_pending = False
        self._stopping: asyncio.Event | None = None
        self._tasks: set[asyncio.Future[Any]] = set()  # sends in flight (held till done)
        #: Messages dropped before a client's queue (the server's thread behind).
        self.inbox_dropped = 0
        self._dropped_gone = 0  # drops of clients that left
        self._sent_gone = 0
        self.clients_served = 0
        self.published = 0

    # ---- the writer's side (any thread, never waits) -------------------------------------------

    def advertise(
        self,
        key: str,
        topic: str,
        encoding: str,
        schema_name: str,
        schema_encoding: str,
        schema: bytes,
    ) -> None:
        """Registers a channel (before :meth:`start` or while serving)."""
        text = (
            base64.b64encode(schema).decode() if schema_encoding == "protobuf" else schema.decode()
        )
        with self._lock:
            cid = len(self._channels) + 1
            rate = self._rates.get(key)
            ch = _Channel(
                cid,
                key,
                {
                    "id": cid,
                    "topic": topic,
                    "encoding": encoding,
                    "schemaName": schema_name,
                    "schema": text,
                    "schemaEncoding": schema_encoding,
                },
                period_ns=round(1e9 / rate) if rate else 0,
            )
            self._channels[key] = ch
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._advertise_all, [ch])

    def publish(self, key: str, messages: list[tuple[int, bytes]]) -> None:
        """Hands messages (log time ns, payload) of channel ``key`` to the clients; returns at
        once. Decimated channels keep the first message of each live period."""
        ch = self._channels.get(key)
        if ch is None or not messages:
            return
        if ch.period_ns:
            kept = []
            for t, data in messages:
                b = t // ch.period_ns
                if b != ch.bucket:
                    ch.bucket = b
                    kept.append((t, data))
            messages = kept
            if not messages:
                return
        if key in LATCHED:
            ch.latched = messages[-1:]
        self.published += len(messages)
        if len(self._inbox) >= self._inbox_max:
            self.inbox_dropped += len(messages)
            return
        self._inbox.append((ch, messages))
        loop = self._loop
        if loop is not None and not self._wake_pending:
            self._wake_pending = True
            with contextlib.suppress(RuntimeError):  # the loop has just closed
                loop.call_soon_threadsafe(self._dispatch)

    # ---- lifecycle -----------------------------------------------------------------------------

    def start(self) -> LiveServer:
        """Binds and serves on a thread of its own; OSError (one line) when the address cannot
        be bound."""
        started = threading.Event()
        failure: list[BaseException] = []

        def main() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            try:
                loop.run_until_complete(self._serve(started, failure))
            finally:
                loop.close()

        self._thread = threading.Thread(target=main, name="iaac-live", daemon=True)
        self._thread.start()
        started.wait(30.0)
        if failure:
            self._thread.join(5.0)
            exc = failure[0]
            raise OSError(
                f"--live = {self.host}:{self.port} cannot be served: "
                f"{getattr(exc, 'strerror', None) or exc}"
            ) from exc
        return self

    async def _serve(self, started: threading.Event, failure: list[BaseException]) -> None:
        from websockets.asyncio.server import serve

        self._stopping = asyncio.Event()
        try:
            server = await serve(
                self._handler,
                self.host,
                self.port,
                subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                max_size=1 << 20,
                compression=None,
            )
        except OSError as exc:
            failure.append(exc)
            started.set()
            return
        self._server = server
        sock = next(iter(server.sockets), None)
        if sock is not None:
            self.port = int(sock.getsockname()[1])
        started.set()
        await self._stopping.wait()
        server.close()
        with contextlib.suppress(Exception):
            await asyncio.wait_for(server.wait_closed(), 5.0)

    def close(self) -> None:
        """Sends what is queued (briefly), closes every connection and stops the thread."""
        loop = self._loop
        if loop is None or self._thread is None:
            return
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(self._dispatch)
            time.sleep(0.05)
            if self._stopping is not None:
                loop.call_soon_threadsafe(self._stopping.set)
        self._thread.join(10.0)
        self._loop = None

    @property
    def address(self) -> str:
        """``ws://host:port`` as clients reach it."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def stats(self) -> dict[str, Any]:
        """Clients served, messages sent and dropped (their queues full, or the inbox)."""
        with self._lock:
            clients = list(self._clients)
        dropped = self._dropped_gone + sum(c.dropped for c in clients)
        return {
            "address": self.address,
            "clients": self.clients_served,
            "connected": len(clients),
            "published": self.published,
            "sent": self._sent_gone + sum(c.sent for c in clients),
            "dropped": dropped + self.inbox_dropped,
        }

    # ---- the server's thread -------------------------------------------------------------------

    def _frame(self, sub: int, t: int, data: bytes) -> bytes:
        return struct.pack("<BIQ", _OP_MESSAGE_DATA, sub, t) + data

    def _dispatch(self) -> None:
        self._wake_pending = False
        clients = list(self._clients)
        while self._inbox:
            ch, messages = self._inbox.popleft()
            for c in clients:
                sub = c.subs.get(ch.id)
                if sub is None:
                    continue
                for t, data in messages:
                    c.put(self._frame(sub, t, data))
        now = time.monotonic()
        for c in clients:
            if c.dropped and now - c._told > 1.0:
                c._told = now
                self._spawn(
                    c,
                    json.dumps(
                        {
                            "op": "status",
                            "level": 1,
                            "id": "iaac-dropped",
                            "message": f"{c.dropped} messages dropped: this client is slower than "
                            "the run (the run goes on)",
                        }
                    ),
                )

    def _advertise_all(self, channels: list[_Channel]) -> None:
        msg = json.dumps({"op": "advertise", "channels": [c.info for c in channels]})
        for c in list(self._clients):
            self._spawn(c, msg)

    def _spawn(self, c: _Client, text: str) -> None:
        """Sends ``text`` to ``c`` in a task of the loop, held until it is done (a client
        gone meanwhile fails it, which ends nothing else)."""
        try:
            task = asyncio.ensure_future(c.ws.send(text))
        except Exception:  # noqa: BLE001 — a client without a connection any more
            return
        self._tasks.add(task)
        task.add_done_callback(self._sent_or_failed)

    def _sent_or_failed(self, task: asyncio.Future[Any]) -> None:
        self._tasks.discard(task)
        if not task.cancelled():
            task.exception()  # retrieved: a client gone mid-send is not an error of the run

    async def _sender(self, c: _Client) -> None:
        while True:
            await c.ready.wait()
            c.ready.clear()
            while c.queue:
                frame = c.queue.popleft()
                await c.ws.send(frame)
                c.sent += 1

    async def _handler(self, ws: Any) -> None:
        c = _Client(ws, self._backlog)
        with self._lock:
            self._clients.add(c)
            channels = list(self._channels.values())
        self.clients_served += 1
        sender = asyncio.ensure_future(self._sender(c))
        try:
            await ws.send(
                json.dumps(
                    {
                        "op": "serverInfo",
                        "name": "iaac run",
                        "capabilities": [],
                        "supportedEncodings": [],
                        "metadata": {},
                        "sessionId": str(time.time_ns()),
                    }
                )
            )
            await ws.send(json.dumps({"op": "advertise", "channels": [ch.info for ch in channels]}))
            async for raw in ws:
                if isinstance(raw, (bytes, bytearray)):
                    continue  # no client-published channels
                self._client_message(c, raw)
        except Exception:  # noqa: BLE001 — a client that goes away mid-send ends its session
            pass
        finally:
            sender.cancel()
            with contextlib.suppress(BaseException):
                await sender
            with self._lock:
                self._clients.discard(c)
            self._dropped_gone += c.dropped
            self._sent_gone += c.sent

    def _client_message(self, c: _Client, raw: str) -> None:
        try:
            msg = json.loads(raw)
        except ValueError:
            return
        op = msg.get("op") if isinstance(msg, dict) else None
        by_id = {ch.id: ch for ch in self._channels.values()}
        if op == "subscribe":
            for s in msg.get("subscriptions") or ():
                ch = by_id.get(s.get("channelId"))
                if ch is None or not isinstance(s.get("id"), int):
                    continue
                c.subs[ch.id] = s["id"]
                for t, data in ch.latched:
                    c.put(self._frame(s["id"], t, data))
        elif op == "unsubscribe":
            gone = set(msg.get("subscriptionIds") or ())
            c.subs = {k: v for k, v in c.subs.items() if v not in gone}
