"""The process table of MASC: every process, the module that runs it, when it runs and which host
role runs it. The launcher, the profiles, ``masc up``, the trial runners and the in-process runner
all read this one table (``masc.runtime.processes`` defines its entries).

A core entry's module (the service's package) has ``build(cfg, argv) -> Core``; a program
entry's module has ``main(argv)`` and takes ``--trial-config FILE`` and the bus flags.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from masc.runtime.core import Core
from masc.runtime.processes import ProcessEntry, active
from schemas import TrialConfig


def drives(cfg: TrialConfig) -> bool:
    """A vehicle runs (every trial but the surveillance task's training alone)."""
    return not cfg.task_only


def scripted_driver(cfg: TrialConfig) -> bool:
    return drives(cfg) and cfg.driver in ("hands-off", "preview")


def simulated_participant(cfg: TrialConfig) -> bool:
    return cfg.driver == "model"


def person_drives(cfg: TrialConfig) -> bool:
    """A person steers: their gaze comes from the eye tracker (the simulated participant
    publishes its own)."""
    return cfg.driver == "human"


def task_runs(cfg: TrialConfig) -> bool:
    """The surveillance task runs with an urgency or a pace schedule."""
    return cfg.urgency != "none" or bool(cfg.pace_schedule)


P = ProcessEntry
PROCESSES: tuple[ProcessEntry, ...] = (
    P("vehicle", "services.vehicle", run_if=drives, doc="14-DoF plant, trial events"),
    P("wheel_gateway", "services.wheel_gateway", doc="torque envelope, watchdog, the wheel"),
    P("arbiter", "services.arbiter", run_if=drives, doc="control consolidation (Eq. 3.1-3.4)"),
    P("autonomy", "services.autonomy", run_if=drives, doc="speed limit (Eq. 4.2, 4.3), planner"),
    P("driver", "services.driver", run_if=scripted_driver, doc="hands-off/preview driver"),
    P(
        "participant",
        "services.participant",
        identity="driver",
        run_if=simulated_participant,
        doc="the simulated participant's hands, eyes and answers",
    ),
    P(
        "eyes",
        "services.eyes",
        run_if=person_drives,
        roles=("eye",),
        doc="the eye tracker: gaze samples, the device's state",
    ),
    P("workload", "services.workload", run_if=drives, roles=("eye",), doc="workload w, e"),
    P("surveillance", "services.surveillance", run_if=task_runs, doc="secondary task"),
    P(
        "recorder",
        "masc.lab.recorder",
        kind="program",
        realtime_only=True,
        awaited=True,
        doc="every logged topic of each attempt to its MCAP log, metrics.json at its end",
    ),
    P(
        "surveillance_page",
        "services.surveillance.bus_page",
        kind="program",
        run_if=task_runs,
        doc="the surveillance screen in a browser",
    ),
    P(
        "display",
        "services.display",
        kind="program",
        doc="the driver display (3D view in a browser); keyboard/gamepad steering for a person",
    ),
    P(
        "clock",
        "masc.runtime.timebase",
        kind="program",
        roles=("sim", "eye", "experimenter"),
        realtime_only=True,
        doc="the lab's time base: the reference on the sim host, the offset estimate elsewhere",
    ),
    P(
        "foxglove_bridge",
        "services.foxglove_bridge",
        kind="program",
        roles=("experimenter",),
        doc="every logged topic and the 3D scene for Foxglove/Lichtblick, live",
    ),
)


def entry(name: str) -> ProcessEntry:
    for e in PROCESSES:
        if e.name == name:
            return e
    raise KeyError(f"no process {name!r}; known: {[e.name for e in PROCESSES]}")


def build_core(name: str, cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The core of table entry `name` for a trial of `cfg`."""
    e = entry(name)
    if e.kind != "core":
        raise ValueError(f"process {name!r} is a program, not a core")
    return importlib.import_module(e.module).build(cfg, argv)  # type: ignore[no-any-return]


def core_entries(cfg: TrialConfig) -> list[ProcessEntry]:
    """The core processes of a trial of `cfg`, in table order."""
    return [e for e in active(PROCESSES, cfg) if e.kind == "core"]


def build_cores(cfg: TrialConfig) -> list[Core]:
    """Every core of a trial of `cfg` (the in-process runner's set)."""
    return [build_core(e.name, cfg) for e in core_entries(cfg)]
