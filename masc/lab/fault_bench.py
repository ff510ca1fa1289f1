"""`masc bench faults`: the supervision figures of the reliability table, measured on real
processes of the all-in-one deployment during real-time trials:

- a hung service (SIGSTOP): from the stop to the launcher finding it hung (its heartbeat late),
  and to the first heartbeat of its new incarnation;
- a crashed service (SIGKILL): from the kill to the launcher seeing the exit, and to the first
  heartbeat of the restarted process;
- the supervisor killed with SIGKILL mid-trial (its processes get the parent-death signal): from
  the kill to the wheel gateway's last state with the torque at zero, and whether any process was
  left behind.

``python -m masc.lab.fault_bench supervise OUT PORT PROFILE`` is the supervisor of the last case
(one long real-time trial as the host ``sim`` of a profile whose router sits on another host)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from masc.runtime.launcher import Launcher
from schemas import TrialConfig, WheelState

#: the supervised trial of the supervisor-death case
SUPERVISED = TrialConfig(
    trial_id="sup", track="gen:3:450", autonomy="geometric", driver="hands-off",
    obstacles=False, speed="low", max_time_s=90.0,
)  # fmt: skip

#: a profile whose router is another host's: the `sim` host's launcher starts every process but
#: the router (the lab's router outlives the supervisor, so the wheel's last word can be seen)
SPLIT_PROFILE: dict[str, Any] = {
    "name": "split",
    "description": "every process on host sim; the router on host net",
    "router": {"listen": ["tcp/127.0.0.1:7447"], "host": "net"},
    "hosts": {"sim": {"roles": ["sim", "eye", "experimenter"]}, "net": {"roles": ["eye"]}},
    "restart": {"policy": "on-failure", "max_restarts": 3},
}


def _fault_times(name: str, sig: int, at_s: float, seconds: float) -> dict[str, float | None]:
    """One real-time trial; `sig` sent to `name` at trial time `at_s`: seconds from the signal to
    the launcher's finding (hung / crashed) and to the new incarnation's first heartbeat."""
    from masc.lab.trial import run_realtime

    seen: dict[str, float] = {}

    def fault(launcher: Launcher | None, t: float) -> None:
        if launcher is None:
            return
        p = launcher.proc(name)
        if t >= at_s and "sent" not in seen:
            seen["sent"] = time.monotonic()
            seen["pid"] = float(p.popen.pid if p.popen is not None else 0)
            launcher.signal(name, sig)
        if "sent" in seen:
            for when, what in p.history:
                if what in ("hung", "crashed") and when >= seen["sent"] and "found" not in seen:
                    seen["found"] = when
            new = p.popen is not None and p.popen.pid != int(seen["pid"])
            if new and p.beat_at is not None and "back" not in seen:
                seen["back"] = p.beat_at

    cfg = TrialConfig(trial_id=f"bench-{name.replace('_', '-')}", driver="preview",
                      autonomy="geometric", max_time_s=seconds)  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        run_realtime(cfg, Path(d), on_tick=fault)
    sent = seen.get("sent")
    return {
        "found_s": round(seen["found"] - sent, 3) if sent and "found" in seen else None,
        "back_s": round(seen["back"] - sent, 3) if sent and "back" in seen else None,
    }


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except (ProcessLookupError, FileNotFoundError):
        return False


def supervisor_death(workdir: Path) -> dict[str, Any]:
    """Kill the supervisor of a running trial with SIGKILL once the autonomy has pushed the wheel
    for 2 s: how long the wheel still had torque, and which of its processes were left."""
    from masc.runtime.bus import Bus, BusArgs, free_port, open_session

    port = free_port()
    profile = workdir / "split.yaml"
    profile.write_text(yaml.safe_dump(SPLIT_PROFILE))
    router = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert router.stdout is not None
    router.stdout.readline()
    sup: subprocess.Popen[bytes] | None = None
    try:
        with open_session(BusArgs(connect=[f"tcp/127.0.0.1:{port}"])) as s:
            bus = Bus(s, "bench", SUPERVISED.trial_id)
            wheel = bus.inbox(["wheel/state"], any_trial=True)
            procs = bus.inbox(["system/processes"], any_trial=True)
            out = workdir / "out"
            proc = subprocess.Popen(
                [sys.executable, "-m", "masc.lab.fault_bench", "supervise", str(out), str(port),
                 str(profile)],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
            sup = proc
            pids: set[int] = set()
            pushing_since: float | None = None
            deadline = time.monotonic() + 120.0
            while time.monotonic() < deadline:
                for r in procs.poll():
                    pids |= {p.pid for p in r.msg.processes if p.pid}  # type: ignore[attr-defined]
                for r in wheel.poll():
                    m = r.msg
                    if not isinstance(m, WheelState):
                        continue
                    ours = m.header.trial_id == SUPERVISED.trial_id
                    if ours and m.engaged and abs(m.tau_ff_applied_nm) > 0:
                        pushing_since = pushing_since or time.monotonic()
                    elif not m.engaged:
                        pushing_since = None
                if pushing_since is not None and time.monotonic() - pushing_since > 2.0:
                    break
                if proc.poll() is not None:
                    raise RuntimeError(f"the supervised trial ended early (exit {proc.returncode})")
                time.sleep(0.01)
            else:
                raise RuntimeError("the autonomy never pushed the wheel")
            wheel.poll()
            t_kill = time.monotonic_ns()
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
            after = []
            end = time.monotonic() + 5.0
            while time.monotonic() < end:
                after += [r.msg for r in wheel.poll()]
                time.sleep(0.01)
            left = sorted(p for p in pids if _alive(p))
            end = time.monotonic() + 5.0
            while left and time.monotonic() < end:
                time.sleep(0.1)
                left = sorted(p for p in pids if _alive(p))
            wheel.undeclare()
            procs.undeclare()
    finally:
        if sup is not None and sup.poll() is None:
            sup.kill()
        router.terminate()
        router.wait(5)
    states = [m for m in after if isinstance(m, WheelState)]
    driving = [m for m in states if m.tau_ff_applied_nm != 0.0]
    last = states[-1] if states else None
    zero_at = driving[-1].header.t_mono_ns if driving else t_kill
    return {
        "torque_after_kill_s": round((zero_at - t_kill) / 1e9, 4),
        "ended_at_zero": last is not None and last.tau_ff_applied_nm == 0.0 and not last.engaged,
        "processes": len(pids),
        "left_behind": left,
    }


def bench_faults() -> dict[str, Any]:
    from masc.runtime.config import load_params
    from services.wheel_gateway.params import WheelGatewayParams

    hung = _fault_times("arbiter", signal.SIGSTOP, 6.0, 14.0)
    crash = _fault_times("autonomy", signal.SIGKILL, 6.0, 14.0)
    with tempfile.TemporaryDirectory() as d:
        sup = supervisor_death(Path(d))
    budget = load_params("wheel_gateway", WheelGatewayParams).envelope.output_lapse_s
    return {
        "hung_arbiter_found_s": hung["found_s"],
        "hung_arbiter_back_s": hung["back_s"],
        "killed_autonomy_found_s": crash["found_s"],
        "killed_autonomy_back_s": crash["back_s"],
        "supervisor_kill_torque_after_s": sup["torque_after_kill_s"],
        "supervisor_kill_ended_at_zero": sup["ended_at_zero"],
        "supervisor_kill_processes": sup["processes"],
        "supervisor_kill_left_behind": len(sup["left_behind"]),
        "torque_budget_s": budget,
    }


def _supervise(out: Path, port: int, profile: str) -> None:
    from masc.lab.trial import run_realtime

    run_realtime(SUPERVISED, out, profile=profile, port=port, host="sim")


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "supervise":
        _supervise(Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4])
    else:
        sys.exit("usage: python -m masc.lab.fault_bench supervise OUT PORT PROFILE")
