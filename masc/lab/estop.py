"""`masc estop`: the emergency stop from a terminal (a key away), independent of the experimenter
service and the session engine: it publishes `system/estop` on the lab's bus directly; the wheel
gateway holds the torque at exactly zero at once and nothing engages it until it is released
(`masc estop --release`) and the driver presses the resume button (or the experimenter resumes).

    masc estop [--release] [--reason TEXT] [--connect tcp/127.0.0.1:7447]

A stop is repeated for two seconds (a process that joins meanwhile learns it); the experimenter
service repeats its own at 1 Hz while it is active. The physical power cut-off of the wheel's
motor stays the last resort (README, "Reliability").
"""

from __future__ import annotations

import argparse
import sys
import time

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from schemas import EmergencyStop, unstamped


def publish(bus: Bus, active: bool, reason: str = "") -> None:
    bus.publish(
        "system/estop", EmergencyStop(header=unstamped(), active=active, reason=reason), 0.0
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc estop", description=__doc__.split("\n")[0])
    ap.add_argument("--release", action="store_true", help="release the emergency stop")
    ap.add_argument("--reason", default="", help="logged with the stop")
    ap.add_argument("--repeat-s", type=float, default=2.0, help="how long to repeat it")
    add_bus_args(ap)
    a = ap.parse_args(argv)
    with open_session(BusArgs.from_namespace(a).or_identity("estop")) as session:
        bus = Bus(session, "estop", "", a.namespace)
        end = time.monotonic() + a.repeat_s
        while True:
            publish(bus, not a.release, a.reason[:256])
            if time.monotonic() >= end:
                break
            time.sleep(0.1)
        bus.close()
    print("emergency stop " + ("released" if a.release else "sent"), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
