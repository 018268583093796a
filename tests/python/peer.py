"""A second process for the control-socket tests (test_api_socket.py).

    python peer.py [--as UID:GID] squat LOG PATH...   bind each PATH; record in LOG what comes in
    python peer.py [--as UID:GID] ask PATH            one status request; print the reply line
    python peer.py poll PATH THREADS                  connect, status, close, in a loop per thread

``--as`` drops to that user once the modules are imported, so the interpreter need not be
readable by it. ``squat`` answers every line as a daemon would (``{"ok": true, ...}``) and
appends to LOG one ``connect`` line per connection and every byte received; it prints ``ready``
when every PATH listens and runs until killed. ``poll`` counts its exchanges and failures and
prints them as JSON when its standard input closes.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import threading


def _drop(spec: str) -> None:
    uid, gid = (int(x) for x in spec.split(":"))
    os.setgroups([])
    os.setgid(gid)
    os.setuid(uid)


def squat(log: str, paths: list[str]) -> None:
    lock = threading.Lock()
    reply = json.dumps({"ok": True, "status": {"mode": "running"}}).encode() + b"\n"

    def record(data: bytes) -> None:
        with lock, open(log, "ab") as f:
            f.write(data)

    def serve(conn: socket.socket) -> None:
        record(b"connect\n")
        with conn:
            buf = b""
            while chunk := conn.recv(65536):
                record(chunk)
                buf += chunk
                while b"\n" in buf:
                    _, buf = buf.split(b"\n", 1)
                    conn.sendall(reply)

    def accept(server: socket.socket) -> None:
        while True:
            conn, _ = server.accept()
            threading.Thread(target=serve, args=(conn,), daemon=True).start()

    open(log, "ab").close()
    os.umask(0)
    threads = []
    for path in paths:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(path)
        s.listen(128)
        threads.append(threading.Thread(target=accept, args=(s,), daemon=True))
    for t in threads:
        t.start()
    print("ready", flush=True)
    threading.Event().wait()


def ask(path: str) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(10)
        s.connect(path)
        # A refusing daemon may have closed already; its reply is still there.
        with contextlib.suppress(BrokenPipeError, ConnectionResetError):
            s.sendall(b'{"cmd": "status"}\n')
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            buf += chunk
    sys.stdout.write(buf.decode())


def poll(path: str, threads: int) -> None:
    counts = {"ok": 0, "failed": 0}
    lock = threading.Lock()
    done = threading.Event()

    def loop() -> None:
        while not done.is_set():
            try:
                with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                    s.settimeout(5)
                    s.connect(path)
                    s.sendall(b'{"cmd": "status"}\n')
                    buf = b""
                    while not buf.endswith(b"\n"):
                        chunk = s.recv(65536)
                        if not chunk:
                            raise OSError("closed")
                        buf += chunk
                key = "ok"
            except OSError:
                key = "failed"
            with lock:
                counts[key] += 1

    workers = [threading.Thread(target=loop, daemon=True) for _ in range(threads)]
    for w in workers:
        w.start()
    print("ready", flush=True)
    sys.stdin.read()
    done.set()
    for w in workers:
        w.join(10)
    print(json.dumps(counts), flush=True)


def main(argv: list[str]) -> None:
    if argv[0] == "--as":
        _drop(argv[1])
        argv = argv[2:]
    cmd, *rest = argv
    if cmd == "squat":
        squat(rest[0], rest[1:])
    elif cmd == "ask":
        ask(rest[0])
    elif cmd == "poll":
        poll(rest[0], int(rest[1]))
    else:
        raise SystemExit(f"peer.py: unknown command {cmd!r}")


if __name__ == "__main__":
    main(sys.argv[1:])
