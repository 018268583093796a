"""EtherCAT over UDP (``iaac sim --udp``, :class:`iaac.emulate.ethercat.Emulator`) against what a
network can deliver: datagrams longer than an EtherCAT frame, datagrams from a source no reply can
reach (port 0, a broadcast address), and a seeded fuzz of both mixed with ordinary frames.
Serving never stops, every probe interleaved is answered, and the counters (``oversized``,
``send_failed``) say what was dropped.

No UDP socket can be bound to such a source: those datagrams are forged with a raw IP socket
(``IPPROTO_RAW``, the header written here) on loopback, which needs root. The tests that do are
skipped when not root, except under ``CI=true`` where they fail. Every forged source is one whose
reply stays on this machine or is refused by the socket: a loopback address with port 0 or with
the port of a socket the test holds, or a broadcast address.
"""

from __future__ import annotations

import os
import random
import signal
import socket
import struct
import subprocess
import sys
import time
from collections import Counter

import pytest

from iaac.emulate.ethercat import Emulator, Stats
from netns import unavailable

#: The longest payload answered: the longest EtherCAT frame (docs/ecat-sim.md).
MAX_PAYLOAD = 1514
#: The largest UDP payload IPv4 carries.
MAX_UDP = 65507
#: How long any one expected event may take.
DEADLINE = 5.0
BRD, APRD, FPRD, LRD = 0x07, 0x01, 0x04, 0x0A

Address = tuple[str, int]


def _frame(*datagrams: tuple[int, int, int, bytes]) -> bytes:
    """An EtherCAT-over-UDP payload of ``(command, index, address, data)`` datagrams."""
    body = b""
    for i, (cmd, index, address, data) in enumerate(datagrams):
        more = 0x8000 if i + 1 < len(datagrams) else 0
        body += struct.pack("<BBIHH", cmd, index, address, len(data) | more, 0) + data + b"\0\0"
    return struct.pack("<H", len(body) | 0x1000) + body


def _probe_frame(index: int) -> bytes:
    """A BRD of the ESC type register: read-only, answered by all eight SubDevices."""
    return _frame((BRD, index, 0x0000 << 16, bytes(2)))


def _longest_frame() -> bytes:
    """The longest payload answered: one BRD whose data fills it."""
    f = _frame((BRD, 7, 0x1000 << 16, bytes(MAX_PAYLOAD - 2 - 10 - 2)))
    assert len(f) == MAX_PAYLOAD
    return f


def _valid(p: bytes) -> bool:
    """Whether the ESC accepts the payload (ecat-sim's ``frame::validate``)."""
    if len(p) < 2:
        return False
    header = p[0] | p[1] << 8
    declared = header & 0x7FF
    if header >> 12 != 1 or declared > len(p) - 2:
        return False
    body, offset = p[2 : 2 + declared], 0
    while True:
        if offset + 12 > len(body):
            return False
        word = body[offset + 6] | body[offset + 7] << 8
        offset += 10 + (word & 0x7FF) + 2
        if offset > len(body):
            return False
        if not word & 0x8000:
            return True


def _address(text: str) -> Address:
    host, port = text.rsplit(":", 1)
    return host, int(port)


class _Prober:
    """A socket that probes the server and checks the answer."""

    def __init__(self, to: Address) -> None:
        self.to = to
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(DEADLINE)
        self.sent = 0

    def probe(self) -> None:
        """Probe and require the right answer within the deadline: the readiness signal, and
        the proof that serving goes on."""
        index = self.sent % 251
        req = _probe_frame(index)
        self.sock.sendto(req, self.to)
        self.sent += 1
        try:
            reply, _ = self.sock.recvfrom(MAX_UDP)
        except TimeoutError:
            pytest.fail(f"probe {self.sent} unanswered within {DEADLINE} s")
        assert len(reply) == len(req), "a reply is the request, processed in place"
        assert reply[3] == index, "the probe's own reply"
        assert reply[12] == 0x11, "ESC type 0x11"
        assert struct.unpack_from("<H", reply, 14)[0] == 8, "working counter: eight ESCs"

    def close(self) -> None:
        self.sock.close()


class _Forger:
    """A raw IPv4 socket that sends UDP datagrams with any source address and port."""

    def __init__(self) -> None:
        if os.geteuid() != 0:
            unavailable("not root: cannot open a raw IP socket to forge sources")
        try:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
        except OSError as exc:
            unavailable(f"raw IP socket: {exc}")

    def send(self, src: Address, dst: Address, payload: bytes) -> None:
        """No UDP checksum (IPv4 allows it); the kernel fills the IP checksum and id."""
        ip = struct.pack(
            "!BBHHHBBH4s4s",
            0x45,
            0,
            28 + len(payload),
            0,
            0,
            64,
            socket.IPPROTO_UDP,
            0,
            socket.inet_aton(src[0]),
            socket.inet_aton(dst[0]),
        )
        udp = struct.pack("!HHHH", src[1], dst[1], 8 + len(payload), 0)
        assert self.sock.sendto(ip + udp + payload, (dst[0], 0)) == 28 + len(payload)

    def close(self) -> None:
        self.sock.close()


def _unreachable_sources(sink: int) -> list[Address]:
    """Sources whose reply the socket refuses: port 0 (EINVAL), a broadcast address without
    SO_BROADCAST (EACCES); ``sink`` is the port of a socket the test holds."""
    return [
        ("127.0.0.1", 0),
        ("255.255.255.255", sink),
        ("255.255.255.255", 0),
        ("127.255.255.255", sink),
        ("0.0.0.0", 0),  # the kernel writes 127.0.0.1: port 0 again
    ]


def _received(emu: Emulator, n: int) -> Stats:
    """The counters once ``n`` frames have arrived (two sockets' datagrams may cross), failing if
    serving ends or the deadline passes."""
    end = time.monotonic() + DEADLINE
    while (s := emu.stats()).frames_in < n:
        assert not emu.wait(0.001), f"serving ended: {s}"
        assert time.monotonic() < end, f"only {s} of {n} frames received"
    return s


def test_datagrams_longer_than_an_ethercat_frame_are_dropped_and_counted():
    with Emulator(udp="127.0.0.1:0") as emu:
        assert emu.udp_address is not None
        addr = _address(emu.udp_address)
        p = _Prober(addr)
        try:
            p.probe()
            longest = _longest_frame()
            p.sock.sendto(longest, addr)
            reply, _ = p.sock.recvfrom(MAX_UDP)
            assert len(reply) == MAX_PAYLOAD, "the longest frame is answered whole"
            # The same frame with trailing bytes: its first 1514 bytes are a valid frame, so a
            # server reading only those would answer it.
            sizes = [MAX_PAYLOAD + 1, 1600, 9000, MAX_UDP]
            for size in sizes:
                p.sock.sendto(longest.ljust(size, b"\xa5"), addr)
                p.probe()  # the next datagram on this socket is the probe's reply
        finally:
            p.close()
        want = 2 + 2 * len(sizes)
        assert _received(emu, want) == Stats(
            frames_in=want,
            frames_out=2 + len(sizes),
            malformed=0,
            lost=0,
            oversized=len(sizes),
            send_failed=0,
        )
        assert emu.running
    assert emu.stop().oversized == len(sizes)


def test_iaac_sim_serves_on_past_unreachable_sources_and_oversized_datagrams():
    forger = _Forger()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "iaac", "sim", "--udp", "127.0.0.1:0"],
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    p = None
    try:
        sink.bind(("127.0.0.1", 0))
        assert proc.stderr is not None
        first = proc.stderr.readline()  # announced once the socket is bound
        assert "8 SubDevices on UDP 127.0.0.1:" in first, first
        addr = _address(first.split()[-1])
        p = _Prober(addr)
        p.probe()
        bad = _unreachable_sources(sink.getsockname()[1])
        for src in bad:
            forger.send(src, addr, _probe_frame(99))
            p.probe()
        oversized = _longest_frame() + b"\0"
        forger.send(bad[0], addr, oversized)
        p.sock.sendto(oversized.ljust(9000, b"\0"), addr)
        p.probe()
        assert proc.poll() is None, "still serving"
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
        if p is not None:
            p.close()
        sink.close()
        forger.close()
    assert proc.returncode == 0, rest
    n = len(bad)
    assert (
        f"{1 + 2 * n + 3} frames in, {n + 2} out, 0 malformed, 0 lost, 2 oversized, {n} send failed"
    ) in rest, rest


def _read_frame(rng: random.Random) -> bytes:
    """One to three read datagrams (reads leave the probe's answer as it is)."""
    return _frame(
        *(
            (
                rng.choice((BRD, APRD, FPRD, LRD)),
                rng.randrange(256),
                rng.getrandbits(32),
                bytes(rng.randrange(64)),
            )
            for _ in range(rng.randint(1, 3))
        )
    )


def _random_len(rng: random.Random, most: int) -> int:
    if rng.randrange(8) == 0:
        return min(
            most, rng.choice((0, 1, 2, 13, 14, MAX_PAYLOAD - 1, MAX_PAYLOAD, MAX_PAYLOAD + 1))
        )
    return rng.randint(0, most)


def _fuzz_payload(rng: random.Random) -> bytes:
    kind = rng.randrange(6)
    if kind == 0:  # random bytes
        return rng.randbytes(_random_len(rng, MAX_PAYLOAD + 64))
    d = _read_frame(rng)
    if kind == 1:
        return d
    if kind == 2:  # trailing bytes, up to and past the limit
        return d.ljust(_random_len(rng, MAX_PAYLOAD + 64), bytes([rng.randrange(256)]))
    if kind == 3:  # cut short
        return d[: rng.randrange(len(d))]
    if kind == 4:  # bits flipped (a write may come out of it: the probe reads a read-only register)
        b = bytearray(d)
        for _ in range(rng.randint(1, 3)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return bytes(b)
    # Oversized: padded past the limit, now and then to the most UDP carries.
    size = (
        MAX_UDP - rng.randrange(64)
        if rng.randrange(16) == 0
        else MAX_PAYLOAD + 1 + rng.randrange(3000)
    )
    return d.ljust(size, b"\0")


def test_a_seeded_udp_fuzz_with_odd_sources_never_stops_serving():
    """A few thousand datagrams (random, valid, cut, flipped, padded, oversized), a quarter from
    unreachable sources and a quarter from forged reachable ones, with a probe after every
    batch; the counters match what each datagram had to become, exactly."""
    count = int(os.environ.get("UDP_FUZZ_DATAGRAMS", "3000"))
    rng = random.Random(int(os.environ.get("UDP_FUZZ_SEED", "20261214")))
    forger = _Forger()
    start = time.monotonic()
    fates: Counter[str] = Counter()
    fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # Replies to ordinary and to reachable forged sources land here, unread.
        fuzz.bind(("127.0.0.1", 0))
        sink = fuzz.getsockname()[1]
        bad = _unreachable_sources(sink)
        with Emulator(udp="127.0.0.1:0") as emu:
            assert emu.udp_address is not None
            addr = _address(emu.udp_address)
            p = _Prober(addr)
            try:
                p.probe()
                sent = 0
                while sent < count:
                    # A batch of a few small datagrams, or ending at its first large one, then a
                    # probe: a batch always fits the server's receive buffer, none is lost.
                    for _ in range(rng.randint(1, 8)):
                        d = _fuzz_payload(rng)
                        source = rng.randrange(4)
                        if len(d) > MAX_PAYLOAD:
                            fates["oversized"] += 1
                        elif not _valid(d):
                            fates["malformed"] += 1
                        elif source == 0:
                            fates["send_failed"] += 1
                        else:
                            fates["frames_out"] += 1
                        if source == 0:
                            forger.send(rng.choice(bad), addr, d)
                        elif source == 1:
                            # Anywhere in 127/8 on the fuzz socket's port: nobody else's.
                            forger.send(
                                (f"127.{rng.randrange(256)}.{rng.randrange(256)}.1", sink), addr, d
                            )
                        else:
                            fuzz.sendto(d, addr)
                        sent += 1
                        if len(d) > 5000:
                            break
                    p.probe()
                    assert time.monotonic() - start < 20, f"{sent} datagrams took too long"
                stats = _received(emu, sent + p.sent)
                assert emu.running
            finally:
                p.close()
        assert emu.stop() == stats
    finally:
        fuzz.close()
        forger.close()
    print(
        f"{sent} fuzzed datagrams and {p.sent} probes in {time.monotonic() - start:.2f} s: {stats}"
    )
    assert stats == Stats(
        frames_in=sent + p.sent,
        frames_out=fates["frames_out"] + p.sent,
        malformed=fates["malformed"],
        lost=0,
        oversized=fates["oversized"],
        send_failed=fates["send_failed"],
    )
    assert min(fates["oversized"], fates["malformed"], fates["send_failed"]) > 0, fates
