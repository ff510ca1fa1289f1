"""Entry point of one core process, the generic shell of the process table:

    python -m masc.runtime.service MODULE --trial-config FILE [--run realtime|lockstep]
                                   [bus flags] [flags of the core's own build()]

MODULE defines ``build(cfg, argv) -> Core`` (a service's core module, e.g.
``services.arbiter.core``); flags this entry does not know are handed to that ``build``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from masc.runtime.core import Core
from masc.runtime.shell import StopFlag, run_lockstep, run_realtime
from schemas import TrialConfig


class CoreFactory(Protocol):
    def __call__(self, cfg: TrialConfig, argv: Sequence[str] = ()) -> Core: ...


def factory(module: str) -> CoreFactory:
    """The ``build`` function of a core module named in the process table."""
    mod = importlib.import_module(module)
    build = getattr(mod, "build", None)
    if build is None:
        raise AttributeError(f"{module} has no build(cfg, argv) function")
    return build  # type: ignore[no-any-return]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-service")
    ap.add_argument("module", help="core module with build(cfg, argv), e.g. services.arbiter.core")
    ap.add_argument("--trial-config", required=True, help="TrialConfig JSON file")
    ap.add_argument("--run", choices=["realtime", "lockstep"], default="realtime")
    add_bus_args(ap)
    a, rest = ap.parse_known_args(argv)
    cfg = TrialConfig.model_validate_json(Path(a.trial_config).read_text())
    stop = StopFlag()
    stop.install()
    core = factory(a.module)(cfg, rest)
    bus_args = BusArgs.from_namespace(a)
    with open_session(bus_args) as session:
        bus = Bus(session, core.name, cfg.trial_id, bus_args.namespace)
        try:
            if a.run == "realtime":
                run_realtime(core, bus, cfg.t0_mono_ns, stop)
            else:
                run_lockstep(core, bus, stop)
        finally:
            bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
