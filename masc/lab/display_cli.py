"""`masc display`: the driver view outside the demo.

masc display --replay DIR/trial.mcap [--speed 1] [--paused] [--theme offroad] ...
    serve a recorded trial's view at real speed, with pause and seek (services/display)
masc display --drive [--track 1] [--refresh-hz 2.5] [--theme offroad] [--out DIR] ...
    a real-time trial that you drive in the browser (J/L or a gamepad): every module its
    own process, the trial logged to DIR/trial.mcap like any other
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pydantic import ValidationError


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if "--replay" in args or any(a.startswith("--replay=") for a in args):
        from services.display import main as display_main

        return display_main(args)
    ap = argparse.ArgumentParser(prog="masc display", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("--drive", action="store_true", help="drive a real-time trial in the browser")
    ap.add_argument("--track", default="1")
    ap.add_argument("--refresh-hz", type=float, default=20.0)
    ap.add_argument("--theme", choices=["road", "offroad"], default=None)
    ap.add_argument("--consolidation", default="none",
                    choices=["none", "adaptive", "torque-adaptive", "modified"])  # fmt: skip
    ap.add_argument("--speed", default="low")
    ap.add_argument("--bias-m", type=float, default=0.0)
    ap.add_argument("--obstacle-count", type=int, default=4)
    ap.add_argument("--urgency", default="none", choices=["none", "low", "high"])
    ap.add_argument("--max-time-s", type=float, default=300.0)
    ap.add_argument("--profile", default="all-in-one")
    ap.add_argument("--out", default="runs/drive")
    a = ap.parse_args(args)
    if not a.drive:
        ap.print_help()
        return 2
    from masc.lab.cli import Progress, default_autonomy
    from masc.lab.trial import run_realtime
    from schemas import TrialConfig
    from services.display import url

    try:
        cfg = TrialConfig(
            trial_id="drive",
            track=a.track,
            driver="human",
            autonomy=default_autonomy(),
            consolidation=a.consolidation,
            speed=a.speed,
            bias_m=a.bias_m,
            obstacles=a.obstacle_count > 0,
            obstacle_count=max(a.obstacle_count, 0),
            urgency=a.urgency,
            refresh_hz=a.refresh_hz,
            max_time_s=a.max_time_s,
            mode="realtime",
        )
    except ValidationError as exc:
        print(f"masc display: {exc.errors(include_url=False)[0]['msg']}", file=sys.stderr)
        return 2
    print(f"driver view: {url()}  (J steers left, L right, or a gamepad; F full screen)")
    if cfg.urgency != "none":
        print(f"road and surveillance task on one page: {url()}?layout=combined")
    out = Path(a.out)
    prog = Progress(cfg.max_time_s, "drive")
    extra = {"display": ["--theme", a.theme]} if a.theme else None
    res = run_realtime(cfg, out, prog, profile=a.profile, process_args=extra)
    prog.done()
    print(json.dumps(res.metrics, indent=2, sort_keys=True))
    print(f"log: {out / 'trial.mcap'}  (replay: masc display --replay {out / 'trial.mcap'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
