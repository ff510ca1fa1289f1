"""`masc` command line: trials, the demo, the launcher, benchmarks, studies, analysis."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from pydantic import ValidationError

from schemas import TrialConfig
from schemas.trial import AutonomyKind, task_urgency


def _trial_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--track", default="1", help="1..6 or gen:SEED")
    p.add_argument("--driver", choices=["hands-off", "preview", "model"], default="preview")
    p.add_argument("--autonomy", choices=["nmpc", "geometric"], default=None)
    p.add_argument(
        "--consolidation",
        choices=["none", "adaptive", "torque-adaptive", "modified"],
        default="none",
    )
    p.add_argument(
        "--speed", choices=["low", "high", "constant", "adaptive", "torque-adaptive"], default="low"
    )
    p.add_argument("--bias-m", type=float, default=0.0)
    p.add_argument("--workload", default="known:50", help="known:W or estimator")
    p.add_argument("--obstacles", dest="obstacles", action="store_true", default=True)
    p.add_argument("--no-obstacles", dest="obstacles", action="store_false")
    p.add_argument("--obstacle-count", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--urgency", choices=["none", "low", "high"], default="none")
    p.add_argument("--pace-schedule", default="", help="e.g. high,low for the two track halves")
    p.add_argument("--refresh-hz", type=float, default=20.0)
    p.add_argument("--participant-seed", type=int, default=0)
    p.add_argument("--population", default="default")
    p.add_argument("--max-time-s", type=float, default=300.0)
    p.add_argument("--mode", choices=["inprocess", "lockstep", "realtime"], default="inprocess")
    p.add_argument("--trial-id", default=None)
    p.add_argument("--out", default=None, help="output folder (default runs/<trial-id>)")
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
    trial_id = a.trial_id or time.strftime("trial-%Y%m%d-%H%M%S")
    sched = [s for s in a.pace_schedule.split(",") if s] if a.pace_schedule else []
    urgency = task_urgency(a.urgency, sched)
    return TrialConfig(
        trial_id=trial_id,
        track=str(a.track),
        driver=a.driver,
        autonomy=a.autonomy or default_autonomy(),
        consolidation=a.consolidation,
        speed=a.speed,
        bias_m=a.bias_m,
        workload=a.workload,
        obstacles=a.obstacles,
        obstacle_count=a.obstacle_count,
        seed=a.seed,
        urgency=urgency,
        pace_schedule=sched,
        refresh_hz=a.refresh_hz,
        participant_seed=a.participant_seed,
        population=a.population,
        max_time_s=a.max_time_s,
        mode=a.mode,
    )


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
    prog = Progress(cfg.max_time_s, f"{cfg.mode} trial {cfg.trial_id}")
    res = run_trial(cfg, out, prog)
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


def cmd_demo(a: argparse.Namespace) -> int:
    from masc.lab.trial import run_realtime

    cfg = TrialConfig(
        trial_id="demo",
        track=a.track,
        driver=a.driver,
        autonomy=default_autonomy(),
        consolidation=a.consolidation,
        speed=a.speed,
        workload=a.workload,
        mode="realtime",
        max_time_s=a.max_time_s,
        urgency=a.urgency,
    )
    out = Path(a.out)
    print(
        f"demo: all-in-one profile in real time on track {cfg.track}: {cfg.driver} driver, "
        f"{cfg.autonomy} autonomy, consolidation {cfg.consolidation}, speed {cfg.speed}, "
        f"workload {cfg.workload}, urgency {cfg.urgency}; every module its own process",
        flush=True,
    )
    if cfg.urgency != "none":
        print("surveillance screen: http://127.0.0.1:8765/", flush=True)
    from services.display import url as display_url

    print(f"driver view:         {display_url()}", flush=True)
    prog = Progress(cfg.max_time_s, "demo")
    res = run_realtime(cfg, out, prog)
    prog.done()
    print(json.dumps(res.metrics, indent=2, sort_keys=True))
    print(f"log:       {out / 'trial.mcap'}")
    print(f"metrics:   {out / 'metrics.json'}")
    print(f"processes: {out / 'logs'}")
    print(f"plot:      {_trial_plot(out, 'demo')}")
    return 0


def _trial_plot(out: Path, title: str) -> Path:
    """Path, lateral error, torques, beta, w and speed of the trial over distance (PNG)."""
    from analysis.plots import trial_plot

    png = out / "trial.png"
    trial_plot(out / "trial.mcap", png, title)
    return png


def cmd_up(a: argparse.Namespace) -> int:
    from masc.lab.processes import PROCESSES
    from masc.runtime.bus import Bus, open_session
    from masc.runtime.launcher import Launcher, load_profile
    from schemas import ProcessStates, unstamped

    cfg = TrialConfig(
        trial_id=a.trial_id,
        track=a.track,
        driver=a.driver,
        autonomy=default_autonomy(),
        mode="realtime",
        t0_mono_ns=time.monotonic_ns() + 3_000_000_000,
    )
    profile = load_profile(a.profile)
    launcher = Launcher(profile, PROCESSES, cfg, Path(a.workdir), "realtime", a.port, host=a.host)
    launcher.start()
    print(
        f"profile {profile.name}: router on {launcher.router_endpoints}; Ctrl-C stops", flush=True
    )
    last: dict[str, str] = {}
    try:
        with open_session(launcher.bus_args) as session:
            bus = Bus(session, "launcher", cfg.trial_id)
            while True:
                states = launcher.poll()
                for s in states:
                    if last.get(s.name) != s.state:
                        print(
                            f"{s.name:14s} {s.state:10s} pid={s.pid} restarts={s.restarts}",
                            flush=True,
                        )
                        last[s.name] = s.state
                t = max(0.0, (time.monotonic_ns() - cfg.t0_mono_ns) / 1e9)
                bus.publish(
                    "system/processes",
                    ProcessStates(header=unstamped(), profile=profile.name, processes=states),
                    t,
                )
                time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        codes = launcher.stop()
        print("stopped:", codes)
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


# Sub-commands whose argument parsing lives with their module: `masc NAME ...` -> module.main(argv)
DELEGATED = {
    "analyze": ("analysis.cli", "main", "study tables, ANOVA, plots and an HTML report of DIR"),
    "display": ("masc.lab.display_cli", "main", "replay a trial's driver view; drive in a browser"),
    "doctor": ("masc.lab.doctor", "main", "check this machine before a session"),
    "sim": ("masc.lab.sim", "main", "run an in-silico study with simulated participants"),
    "study": ("masc.lab.studies", "main", "list study presets, print schedules"),
    "workload": ("masc.lab.workload_cli", "main", "train and evaluate the workload estimator"),
}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="masc", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser("trial", help="run one trial")
    _trial_args(p)
    p.set_defaults(func=cmd_trial)

    p = sub.add_parser("demo", help="all-in-one profile in real time for one trial")
    p.add_argument("--track", default="1")
    # the preset condition: Experiment 5's adaptive consolidation and adaptive speed, with the
    # simulated participant, the live workload estimate and the high-urgency surveillance task
    p.add_argument("--driver", default="model", choices=["hands-off", "preview", "model"])
    p.add_argument(
        "--consolidation",
        default="modified",
        choices=["none", "adaptive", "torque-adaptive", "modified"],
    )
    p.add_argument(
        "--speed",
        default="adaptive",
        choices=["low", "high", "constant", "adaptive", "torque-adaptive"],
    )
    p.add_argument("--workload", default="estimator", help="known:W or estimator")
    p.add_argument("--urgency", default="high", choices=["none", "low", "high"])
    p.add_argument("--max-time-s", type=float, default=150.0)
    p.add_argument("--out", default="runs/demo")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("up", help="start a deployment profile and supervise it")
    p.add_argument("--profile", default="all-in-one")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--track", default="1")
    p.add_argument("--driver", default="preview")
    p.add_argument("--trial-id", default="live")
    p.add_argument("--workdir", default="runs/up")
    p.add_argument("--host", default=None, help="start only this host's processes of the profile")
    p.set_defaults(func=cmd_up)

    for name, (_, _, help_text) in DELEGATED.items():
        sub.add_parser(name, help=help_text, add_help=False)

    p = sub.add_parser("bench", help="print benchmark figures")
    p.add_argument("name", help="plant | trial | bus | arbiter | all (and others as listed)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--backend", default="ipopt")
    p.add_argument("--solves", type=int, default=200)
    p.set_defaults(func=cmd_bench)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:
        import importlib

        mod, fn, _ = DELEGATED[argv[0]]
        return int(getattr(importlib.import_module(mod), fn)(argv[1:]) or 0)
    ap = build_parser()
    a = ap.parse_args(argv)
    return int(a.func(a) or 0)


if __name__ == "__main__":
    sys.exit(main())
