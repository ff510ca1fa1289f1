"""Entry point of one core process, the generic shell of the process table:

    python -m masc.runtime.service MODULE --name NAME [--run realtime|lockstep]
                                   [--trial-config FILE] [bus flags] [flags of build()]

MODULE defines ``build(cfg, argv) -> Core`` (a service's package, e.g. ``services.arbiter``);
flags this entry does not know are handed to that ``build``. In real time the process is
long-lived (``masc.runtime.shell.serve``): each attempt's configuration comes with the runner's
``trial/control`` prepare command. A module that sets ``RUNS_BETWEEN_TRIALS = True`` also runs a
core between attempts (the wheel gateway: the wheel is read all the time). In lockstep the
process serves the one trial of ``--trial-config``.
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
from masc.runtime.shell import EXIT_DEADLINE_S, StopFlag, run_lockstep, serve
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
    ap.add_argument("--name", default=None, help="process-table name (default: the module's)")
    ap.add_argument("--identity", default=None, help="bus identity (default: the name)")
    ap.add_argument("--trial-config", default=None, help="TrialConfig JSON file")
    ap.add_argument("--run", choices=["realtime", "lockstep"], default="realtime")
    add_bus_args(ap)
    a, rest = ap.parse_known_args(argv)
    cfg = (
        TrialConfig.model_validate_json(Path(a.trial_config).read_text())
        if a.trial_config
        else None
    )
    stop = StopFlag()
    stop.install(exit_deadline_s=EXIT_DEADLINE_S)
    build = factory(a.module)
    name = a.name or a.module.rsplit(".", 1)[-1]
    bus_args = BusArgs.from_namespace(a).or_identity(a.identity or name)
    with open_session(bus_args) as session:
        if a.run == "realtime":
            between = None
            if getattr(importlib.import_module(a.module), "RUNS_BETWEEN_TRIALS", False):
                between = cfg or TrialConfig(trial_id="between")
            serve(build, rest, session, bus_args.namespace, name, stop, between, a.identity)
            return 0
        if cfg is None:
            ap.error("--run lockstep needs --trial-config")
        core = build(cfg, rest)
        bus = Bus(session, core.name, cfg.trial_id, bus_args.namespace)
        try:
            run_lockstep(core, bus, stop)
        finally:
            bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
