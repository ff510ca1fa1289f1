"""A Zenoh router (zenoh-python in router mode) on explicit endpoints, multicast scouting off."""

from __future__ import annotations

import argparse
import sys

from masc.runtime.bus import BusArgs, open_session
from masc.runtime.shell import StopFlag


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-router")
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--config", default=None)
    ap.add_argument("--pki", default=None, help="lab PKI folder: mutual TLS and access control")
    a = ap.parse_args(argv)
    stop = StopFlag()
    stop.install()
    args = BusArgs(mode="router", listen=a.listen or ["tcp/127.0.0.1:7447"], config=a.config,
                   pki=a.pki)  # fmt: skip
    with open_session(args):
        print(f"router listening on {', '.join(args.listen)}", flush=True)
        while not stop.event.wait(0.5):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
