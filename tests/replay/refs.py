"""`make refs`: the process-replay references.

    python tests/replay/refs.py              # regenerate every case's reference outputs
    python tests/replay/refs.py --case arbiter
    python tests/replay/refs.py --record     # record the input log again (a real-time trial)

The input log (tests/data/replay_trial.mcap) is recorded once, from a real-time trial of
replay_cases.RECORD_CONFIG (router and one process per service on this machine) with the faults
of replay_cases.RECORD_FAULTS injected, and kept: only the keys some replayed core reads,
zstd-compressed. The references are regenerated from it
whenever a core's behaviour changes on purpose; commit them with the change (docs/testing.md).
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))

import replay_cases as rc

from masc.lab.trial import run_realtime
from masc.runtime.bus import free_port
from masc.runtime.launcher import Launcher
from masc.runtime.mcaplog import TrialLogWriter, read_log, read_metadata


def _faults(faults: tuple[rc.Fault, ...]) -> Callable[[Launcher, float], None]:
    """run_realtime's on_tick: freeze each fault's process at its time, resume it after."""
    stopped: set[int] = set()
    resumed: set[int] = set()

    def tick(launcher: Launcher, t: float) -> None:
        for i, f in enumerate(faults):
            if i not in stopped and t >= f.t_s:
                launcher.signal(f.process, signal.SIGSTOP)
                stopped.add(i)
                print(f"  t={t:6.2f} s: {f.process} frozen ({f.why})", flush=True)
            if i in stopped and i not in resumed and t >= f.t_s + f.duration_s:
                launcher.signal(f.process, signal.SIGCONT)
                resumed.add(i)
                print(f"  t={t:6.2f} s: {f.process} resumed", flush=True)

    return tick


def record(dest: Path) -> None:
    """One real-time trial of RECORD_CONFIG with RECORD_FAULTS; its log, cut to the replayed
    cores' input keys."""
    keep = set(rc.input_keys())
    with tempfile.TemporaryDirectory(prefix="masc-replay-") as tmp:
        out = Path(tmp)
        port = free_port()
        res = run_realtime(
            rc.RECORD_CONFIG,
            out,
            process_args={"surveillance_page": ["--port", str(port)]},
            on_tick=_faults(rc.RECORD_FAULTS),
        )
        m = res.metrics
        print(
            f"recorded a real-time trial: {res.sim_s:.1f} s, stopped by {res.stopped_by}, "
            f"completed {m.get('completed')}, obstacles hit {m.get('obstacles_hit')}"
        )
        md = read_metadata(out / "trial.mcap")
        md.pop("log_format_version", None)
        dest.parent.mkdir(parents=True, exist_ok=True)
        n = 0
        cut = out / "cut.mcap"  # the writer never overwrites: written aside, then moved
        # one flush at the end: whole 256 KiB chunks compress far better than 100 ms ones
        with TrialLogWriter(cut, md, compressed=True, flush_interval_ns=10**18) as log:
            for key, msg, t_ns in read_log(out / "trial.mcap", strict=True):
                if key in keep:
                    log.write(key, msg, t_ns)
                    n += 1
        shutil.move(cut, dest)
    print(f"wrote {dest.relative_to(rc.REPO)}: {n} messages, {dest.stat().st_size / 1e6:.2f} MB")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refs", description=__doc__.split("\n\n")[0])
    ap.add_argument("--record", action="store_true", help="record the input log again")
    ap.add_argument("--case", action="append", help="only this case (repeatable)")
    a = ap.parse_args(argv)
    if a.record or not rc.LOG.exists():
        record(rc.LOG)
    log = rc.load_log()
    cases = [rc.case(n) for n in a.case] if a.case else list(rc.CASES)
    failed = 0
    for c in cases:
        t0 = time.perf_counter()
        r = rc.run_case(c, log)
        problems = c.check(r)
        size = rc.write_ref(c, rc.as_rows(r.outputs))
        wall = time.perf_counter() - t0
        state = "ok" if not problems else "NOT MEANINGFUL: " + "; ".join(problems)
        print(
            f"{c.name:20s} {len(r.outputs):6d} outputs {size / 1e3:7.1f} kB {wall:5.1f} s  {state}"
        )
        failed += bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
