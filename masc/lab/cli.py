"""`masc` command line: trials, the demo, the launcher, benchmarks, studies, analysis."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from masc.lab.cliargs import add_model_args, model_values
from schemas import TrialConfig
from schemas.trial import AutonomyKind, task_urgency


def _trial_args(p: argparse.ArgumentParser) -> None:
    """The trial flags: one per TrialConfig field (masc.lab.cliargs), the output folder, the
    deployment profile of a real-time trial, tuning settings."""
    add_model_args(
        p,
        TrialConfig,
        exclude={"t0_mono_ns", "task_only"},
        defaults={"trial_id": None, "autonomy": None},
    )
    p.add_argument("--out", default=None, help="output folder (default runs/<trial-id>)")
    p.add_argument(
        "--profile", default="all-in-one", help="deployment profile of a real-time trial"
    )
    add_settings_arg(p)


def add_settings_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="FILE.KEY=VALUE",
        help="change a tuning value of config/FILE.yaml for this run (repeatable), "
        "e.g. nmpc.backend=acados",
    )


def apply_cli_settings(items: list[str], prog: str) -> bool:
    """Apply --set items; print the error and return False on a bad one."""
    from masc.runtime.config import apply_settings, parse_settings

    try:
        apply_settings(parse_settings(items))
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return False
    return True


def default_autonomy() -> AutonomyKind:
    """The autonomy used when --autonomy is not given (config/autonomy.yaml `default`)."""
    from masc.runtime.config import load_params
    from services.autonomy.core import AutonomyParams

    return load_params("autonomy", AutonomyParams).default


def config_from_args(a: argparse.Namespace) -> TrialConfig:
    fields = model_values(a, TrialConfig)
    fields.setdefault("trial_id", time.strftime("trial-%Y%m%d-%H%M%S"))
    fields.setdefault("autonomy", default_autonomy())
    fields["urgency"] = task_urgency(fields.get("urgency", "none"), fields.get("pace_schedule", []))
    return TrialConfig(**fields)


class Progress:
    """One line of progress on stderr (simulated time reached, and speed vs real time)."""

    def __init__(self, total_s: float, label: str) -> None:
        self.total = total_s
        self.label = label
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, t_sim: float) -> None:
        now = time.perf_counter()
        if now - self.last < 0.5:
            return
        self.last = now
        rt = t_sim / max(1e-9, now - self.t0)
        msg = f"{self.label}: t = {t_sim:6.1f} s simulated ({rt:5.1f}x real time)"
        if self.tty:
            sys.stderr.write("\r" + msg)
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    def done(self) -> None:
        if self.tty:
            sys.stderr.write("\n")


def cmd_trial(a: argparse.Namespace) -> int:
    from masc.lab.trial import run_trial

    if not apply_cli_settings(a.settings, "masc trial"):
        return 2
    try:
        cfg = config_from_args(a)
    except ValidationError as exc:
        print(
            f"masc trial: invalid option: {exc.errors(include_url=False)[0]['msg']}",
            file=sys.stderr,
        )
        return 2
    out = Path(a.out or Path("runs") / cfg.trial_id)
    if (out / "trial.mcap").exists():
        print(f"masc trial: {out / 'trial.mcap'} exists: choose another --out", file=sys.stderr)
        return 2
    prog = Progress(cfg.max_time_s, f"{cfg.mode} trial {cfg.trial_id}")
    res = run_trial(cfg, out, prog, profile=a.profile)
    prog.done()
    print(json.dumps(res.metrics, indent=2, sort_keys=True))
    print(
        f"stopped by {res.stopped_by} at t = {res.sim_s:.2f} s; "
        f"{res.realtime_factor:.1f}x real time"
    )
    print(f"log:     {out / 'trial.mcap'}")
    print(f"metrics: {out / 'metrics.json'}")
    print(f"plot:    {_trial_plot(out, cfg.trial_id)}")
    return 0


def _trial_plot(out: Path, title: str) -> Path:
    """Path, lateral error, torques, beta, w and speed of the trial over distance (PNG)."""
    from analysis.plots import trial_plot

    png = out / "trial.png"
    trial_plot(out / "trial.mcap", png, title)
    return png


#: how often `masc up` says again that the router is out of reach
UNREACHABLE_SAY_S = 5.0


def wait_for_router(
    endpoints: list[str], poll: Callable[[], object], stop: Any, say: Callable[[str], None]
) -> bool:
    """Until one of `endpoints` accepts a TCP connection (or `stop`): says which endpoints are
    out of reach and why, again every UNREACHABLE_SAY_S, while `poll` keeps this host's
    processes supervised. True once reachable."""
    from masc.runtime.launcher import tcp_reachable

    t0 = time.monotonic()
    next_say = 0.0
    while not stop.set:
        why = {e: tcp_reachable(e) for e in endpoints}
        if any(w is None for w in why.values()):
            if next_say:
                say(f"router reachable at {endpoints} after {time.monotonic() - t0:.1f} s")
            return True
        if time.monotonic() >= next_say:
            next_say = time.monotonic() + UNREACHABLE_SAY_S
            detail = "; ".join(f"{e}: {w}" for e, w in why.items())
            say(
                f"cannot reach the router ({detail}); retrying (waiting "
                f"{time.monotonic() - t0:.0f} s; check the router host, the address, the link)"
            )
        poll()
        stop.event.wait(0.5)
    return False


def cmd_up(a: argparse.Namespace) -> int:
    """Supervise this host's share of a profile until Ctrl-C, SIGTERM or SIGHUP: every process
    its roles may need, long-lived (each attempt reaches them over the bus). A host whose router
    is out of reach says so and keeps retrying; a lost router (restarted, a cut link) is said
    and its return too."""
    from masc.lab.processes import PROCESSES
    from masc.runtime.bus import Bus, open_session
    from masc.runtime.launcher import Launcher, load_profile
    from masc.runtime.shell import StopFlag
    from schemas import ProcessStates, unstamped

    profile = load_profile(a.profile)
    args = {"recorder": ["--data", a.data]}
    launcher = Launcher(
        profile, PROCESSES, None, Path(a.workdir), "realtime", a.port, args, host=a.host,
        pki=a.pki,
        connect=a.connect or None, run_router=False if a.no_router else None,
    )  # fmt: skip
    stop = StopFlag()
    stop.install()
    launcher.start()
    where = f"host {a.host}" if a.host else "this machine"
    router = f"router on {launcher.router_endpoints}" if launcher.router else "no router here"
    print(
        f"profile {profile.name} ({where}): {router}; connecting to "
        f"{launcher.bus_args.connect}; Ctrl-C stops",
        flush=True,
    )

    def say(text: str) -> None:
        print(f"masc up: {text}", flush=True)

    last: dict[str, str] = {}

    def poll() -> list:
        states = launcher.poll()
        for s in states:
            if last.get(s.name) != s.state:
                print(f"{s.name:18s} {s.state:10s} pid={s.pid} restarts={s.restarts}", flush=True)
                last[s.name] = s.state
        return states

    try:
        if not wait_for_router(launcher.bus_args.connect, poll, stop, say):
            return 0
        with open_session(launcher.bus_args) as session:
            bus = Bus(session, "launcher", "")
            launcher.attach(bus)  # heartbeats: hung processes found, the supervisor's own sent
            next_states = 0.0
            connected = True
            lost_at = 0.0
            while not stop.set:
                states = poll()
                if time.monotonic() >= next_states:
                    next_states = time.monotonic() + 1.0
                    now_connected = bool(list(session.info.routers_zid()))
                    if connected and not now_connected:
                        lost_at = time.monotonic()
                        say(f"router lost ({launcher.bus_args.connect}); retrying")
                    elif not connected and now_connected:
                        say(f"router back after {time.monotonic() - lost_at:.1f} s")
                    connected = now_connected
                    bus.publish(
                        "system/processes",
                        ProcessStates(header=unstamped(), profile=profile.name, processes=states),
                        0.0,
                    )
                stop.event.wait(0.05)
            bus.close()
    except KeyboardInterrupt:
        pass
    finally:
        codes = launcher.stop()
        print("stopped:", codes, flush=True)
    return 0


def cmd_bench(a: argparse.Namespace) -> int:
    from masc.lab.bench import run_bench

    figures = run_bench(a.name, a)
    if a.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for k, v in figures.items():
            print(f"{k:40s} {v}")
    return 0


def trial_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="masc trial", description="run one trial")
    _trial_args(p)
    return cmd_trial(p.parse_args(argv))


def up_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog="masc up", description="start a deployment profile and supervise it"
    )
    p.add_argument("--profile", default="all-in-one")
    p.add_argument("--port", type=int, default=None, help="the router's port")
    p.add_argument("--workdir", default="runs/up", help="the processes' own logs")
    p.add_argument("--data", default="runs/lab", help="where the recorder writes attempts")
    p.add_argument("--host", default=None, help="start only this host's processes of the profile")
    p.add_argument("--pki", default=None,
                   help="lab PKI folder (masc certs): mutual TLS and access control")  # fmt: skip
    p.add_argument(
        "--connect", action="append", default=[],
        help="router endpoint of this host (default: the profile's), e.g. tcp/10.0.0.1:7447",
    )  # fmt: skip
    p.add_argument(
        "--no-router", action="store_true",
        help="do not start the router here (it runs under a unit of its own: deploy/systemd)",
    )  # fmt: skip
    return cmd_up(p.parse_args(argv))


def bench_main(argv: list[str]) -> int:
    from masc.lab.bench import __doc__ as bench_doc

    p = argparse.ArgumentParser(
        prog="masc bench",
        description=bench_doc,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", help="which benchmark (listed above)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--backend", default="ipopt")
    p.add_argument("--solves", type=int, default=200)
    return cmd_bench(p.parse_args(argv))


#: Every subcommand: `masc NAME ...` -> module.function(argv); each parses its own flags.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "trial": ("masc.lab.cli", "trial_main", "run one trial (in-process, lockstep or real time)"),
    "sim": ("masc.lab.sim", "main", "run an in-silico study with simulated participants"),
    "demo": ("masc.lab.demo", "main", "a short session in real time through the service"),
    "serve": ("services.experimenter_api.main", "main", "the experimenter service (HTTP)"),
    "up": ("masc.lab.cli", "up_main", "start a deployment profile and supervise it"),
    "study": ("masc.lab.studies", "main", "list study presets, print schedules"),
    "analyze": ("analysis.cli", "main", "study tables, ANOVA, plots and an HTML report of DIR"),
    "workload": ("masc.lab.workload_cli", "main", "train and evaluate the workload estimator"),
    "display": ("masc.lab.display_cli", "main", "replay a trial's driver view; drive in a browser"),
    "estop": ("masc.lab.estop", "main", "emergency stop of the wheel's torque (--release)"),
    "certs": ("masc.lab.certs", "main", "the lab's CA and a certificate per process (TLS, ACL)"),
    "doctor": ("masc.lab.doctor", "main", "check this machine before a session"),
    "bench": ("masc.lab.cli", "bench_main", "print benchmark figures"),
    "calibrate": ("masc.lab.calibrate", "main", "the simulated participant vs the reference"),
}


def usage() -> str:
    lines = ["usage: masc COMMAND [options]   (masc COMMAND --help for its options)", ""]
    lines += [f"  {name:9s} {help_text}" for name, (_, _, help_text) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import importlib

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] not in COMMANDS:
        print(f"masc: unknown command {argv[0]!r}\n{usage()}", file=sys.stderr)
        return 2
    mod, fn, _ = COMMANDS[argv[0]]
    return int(getattr(importlib.import_module(mod), fn)(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
