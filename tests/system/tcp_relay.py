"""A small userspace TCP relay between two test namespaces (this kernel has no netem): listens on
LISTEN (host:port), forwards every connection to TARGET (host:port), and applies what the
control file (JSON, re-read every 50 ms) says: `delay_ms` per chunk in each direction
(`delay_up_ms`: eye host -> router only, an asymmetric link), `stall` (hold everything while
true), `drop` (a counter: each increase resets every open connection, the way a lost link ends
a TCP stream). Used by test_lab_hosts.py."""

from __future__ import annotations

import contextlib
import json
import socket
import sys
import threading
import time
from collections import deque
from pathlib import Path

CHUNK = 65536


class Control:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.state = {"delay_ms": 0.0, "delay_up_ms": 0.0, "stall": False, "drop": 0}
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        while True:
            with contextlib.suppress(OSError, ValueError):
                self.state.update(json.loads(self.path.read_text()))
            time.sleep(0.05)


def pipe(src: socket.socket, dst: socket.socket, ctl: Control, up: bool, gen: int) -> None:
    """src -> dst: a chunk goes out at once while the link is clean; otherwise it is held until
    `delay` after it arrived, and nothing moves while stalled."""
    q: deque[tuple[float, bytes]] = deque()
    ready = threading.Event()
    done = threading.Event()
    lock = threading.Lock()

    def clean() -> bool:
        st = ctl.state
        return not st["stall"] and not st["delay_ms"] and not (up and st["delay_up_ms"])

    def reader() -> None:
        try:
            while data := src.recv(CHUNK):
                with lock:
                    if clean() and not q:
                        dst.sendall(data)
                        continue
                    q.append((time.monotonic(), data))
                ready.set()
        except OSError:
            pass
        done.set()
        ready.set()

    threading.Thread(target=reader, daemon=True).start()
    try:
        while not (done.is_set() and not q):
            if ctl.state["drop"] != gen:
                break
            ready.wait(0.05)
            ready.clear()
            while q and ctl.state["drop"] == gen:
                delay = ctl.state["delay_ms"] + (ctl.state["delay_up_ms"] if up else 0.0)
                wait = q[0][0] + delay / 1e3 - time.monotonic()
                if ctl.state["stall"] or wait > 0:
                    time.sleep(0.001 if ctl.state["stall"] else min(wait, 0.001))
                    continue
                with lock:
                    dst.sendall(q.popleft()[1])
    except OSError:
        pass
    for s in (src, dst):
        with contextlib.suppress(OSError):
            s.shutdown(socket.SHUT_RDWR)
        s.close()


def main() -> None:
    listen, target, control = sys.argv[1], sys.argv[2], Path(sys.argv[3])
    lh, lp = listen.rsplit(":", 1)
    th, tp = target.rsplit(":", 1)
    ctl = Control(control)
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((lh, int(lp)))
    srv.listen(16)
    print("relay ready", flush=True)
    while True:
        a, _ = srv.accept()
        try:
            b = socket.create_connection((th, int(tp)), timeout=2.0)
        except OSError:
            a.close()
            continue
        for s in (a, b):
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        gen = ctl.state["drop"]
        threading.Thread(target=pipe, args=(a, b, ctl, True, gen), daemon=True).start()
        threading.Thread(target=pipe, args=(b, a, ctl, False, gen), daemon=True).start()


if __name__ == "__main__":
    main()
