"""A test program that beats like a service, then blocks: `--busy S` announces the block first
(as a service does before building an attempt's core), `--block T` is how long it blocks."""

from __future__ import annotations

import argparse
import time

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from masc.runtime.heartbeat import Beat


def main() -> None:
    ap = argparse.ArgumentParser()
    add_bus_args(ap)
    ap.add_argument("--trial-config")
    ap.add_argument("--busy", type=float, default=0.0)
    ap.add_argument("--block", type=float, default=0.0)
    a = ap.parse_args()
    args = BusArgs.from_namespace(a)
    session = open_session(args)
    bus = Bus(session, "beater", "", args.namespace)
    beat = Beat(bus, "beater")

    def turn(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            beat()
            time.sleep(0.02)

    turn(3.0)  # the router and the supervisor's subscription come up meanwhile
    if a.busy:
        beat.busy(a.busy)
    time.sleep(a.block)
    turn(1.5)
    print("done", flush=True)
    bus.close()
    session.close()


if __name__ == "__main__":
    main()
