"""Process replay: the recorded trial, the replay cases (one per service core and variant), how
their outputs are compared with the pinned references, and what makes a replay meaningful.

Used by tests/replay/test_replay.py (the check), tests/replay/refs.py (``make refs``: records the
input log once, regenerates the references) and tests/replay/mutate.py (``make mutants``).
See docs/testing.md.
"""

from __future__ import annotations

import json
import lzma
import math
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from itertools import pairwise
from pathlib import Path
from typing import Any

from masc.lab.processes import build_core
from masc.runtime.config import SETTINGS_ENV, apply_settings, load_params, raw_config
from masc.runtime.core import Core
from masc.runtime.heartbeat import SUPERVISOR
from masc.runtime.mcaplog import read_log, read_metadata
from masc.runtime.replay import Published, Recorded, receive_rule, replay
from masc.runtime.stamp import stamp
from schemas import (
    AutonomyPlan,
    EmergencyStop,
    GazeSample,
    Heartbeat,
    HumanTorque,
    Message,
    PupilBaselineMm,
    TrialConfig,
    VehicleState,
    WheelCommand,
    WheelState,
    WorkloadEstimate,
    unstamped,
)
from world.steering import SteeringParams

REPO = Path(__file__).resolve().parents[2]
#: the recorded inputs: a real-time trial (every service its own process on the bus)
LOG = REPO / "tests" / "data" / "replay_trial.mcap"
#: the pinned reference outputs, one xz-compressed JSON-lines file per case
REFS = REPO / "tests" / "replay" / "refs"

#: The recorded trial: the simulated participant steering against the geometric autonomy (a
#: biased centre line, so they disagree and beta drops under adaptive consolidation), the
#: adaptive speed limit, two obstacles, the surveillance task at high then low pace (the
#: participant answers some sets, misses others), a known workload of 65 (the live estimator is
#: replayed on the participant's recorded gaze). The track takes about 40 s: the estimator
#: measures its pupil baseline for the first 30 s, and the log stays small (docs/testing.md).
RECORD_CONFIG = TrialConfig(
    trial_id="replay",
    track="gen:3:560",
    driver="model",
    autonomy="geometric",
    consolidation="adaptive",
    speed="adaptive",
    bias_m=0.5,
    workload="known:65",
    obstacles=True,
    obstacle_count=2,
    urgency="high",
    pace_schedule=["high", "low"],
    seed=3,
    participant_seed=3,
    max_time_s=70.0,
)


@dataclass(frozen=True)
class Fault:
    """A process of the recorded trial frozen (SIGSTOP) from t_s to t_s + duration_s (SIGCONT),
    as the system tests inject faults: its outputs stop, its inputs queue up."""

    process: str
    t_s: float
    duration_s: float
    why: str


#: The faults of the recorded trial, so that the replay runs every core's fallbacks as well.
RECORD_FAULTS: tuple[Fault, ...] = (
    Fault("arbiter", 4.0, 0.3, "no command: the wheel's watchdog trips, a fresh engagement"),
    Fault("autonomy", 8.0, 4.5, "no plan: the vehicle's safe stop, the arbiter's plan-stale"),
    Fault("participant", 17.0, 6.0, "hands off: the autonomy drives into the first obstacle"),
    Fault("vehicle", 27.0, 0.5, "no vehicle state: no plan, the display holds its last frame"),
    Fault("workload", 31.0, 1.5, "no estimate: beta = 1 and the speed limit's fallback"),
)

#: The NMPC without its wall-clock budget (config/nmpc.yaml timeout_s: IPOPT's max_wall_time
#: and the limit on a cold retry): deterministic on any machine, whatever its load.
NMPC_DETERMINISTIC: dict[str, Any] = {"nmpc": {"timeout_s": 60.0}}

#: Compared as given nowhere: the publisher's monotonic clock (wall time in a live run; the
#: replay derives it from the tick) and measured wall-clock durations.
IGNORED_ALWAYS = ("header.t_mono_ns",)

#: Reference floats are written with this many significant digits (far below every tolerance).
REF_DIGITS = 10


@dataclass(frozen=True)
class Tolerance:
    """|got - expected| <= abs + rel * |expected| for floats; everything else exactly."""

    rel: float = 1e-7
    abs: float = 1e-9

    def ok(self, got: float, exp: float) -> bool:
        return abs(got - exp) <= self.abs + self.rel * abs(exp)


@dataclass(frozen=True)
class Case:
    """One core replayed on the recorded inputs.

    `process` is the process table entry whose `build(cfg, argv)` makes the core; `overrides`
    change the log's TrialConfig for it (a variant: another planner, driver or workload source);
    `module` is the module of the core's class (what the mutation runner mutates, with
    `delegates`); `check` says why the replay was meaningful (a list of failures, empty when it
    was)."""

    name: str
    process: str
    module: str
    check: Callable[[Replayed], list[str]]
    overrides: dict[str, Any] = field(default_factory=dict)
    tolerance: Tolerance = Tolerance()
    ignored: tuple[str, ...] = ()
    #: further modules of the service whose behaviour the core's outputs show (mutated too)
    delegates: tuple[str, ...] = ()
    #: recorded input keys withheld from the core (a variant: another input path)
    without: tuple[str, ...] = ()
    #: tuning settings in force while the core is built (as `--set FILE.KEY=VALUE`)
    settings: dict[str, Any] = field(default_factory=dict)
    #: input key -> the case whose replayed outputs replace the recorded messages of that key
    upstream: dict[str, str] = field(default_factory=dict)
    #: a change of the recorded inputs (messages added or altered: a fault the trial had not)
    edit: Callable[[list[Recorded]], list[Recorded]] | None = None
    #: windows [start, end) in s in which the core's own process is frozen (not stepped)
    frozen: tuple[tuple[float, float], ...] = ()

    @property
    def ref_path(self) -> Path:
        return REFS / f"{self.name}.jsonl.xz"

    def ignores(self, path: str) -> bool:
        return path in IGNORED_ALWAYS or path in self.ignored


@dataclass
class Replayed:
    """The outputs of one replay, with the log's facts the checks need."""

    case: Case
    outputs: list[Published]
    obstacles_s: list[float]
    duration_s: float

    def of(self, key: str) -> list[Any]:
        return [p.msg for p in self.outputs if p.key == key and not p.shutdown]


# -- the recorded log ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Log:
    config: TrialConfig
    metadata: dict[str, str]
    recorded: tuple[Recorded, ...]

    @property
    def t_end_s(self) -> float:
        return max(r.log_time_ns for r in self.recorded) / 1e9

    @property
    def obstacles_s(self) -> list[float]:
        return [float(v) for v in json.loads(self.metadata["obstacles_s"])]


@cache
def load_log(path: Path = LOG) -> Log:
    if not path.exists():
        raise FileNotFoundError(f"{path} missing: record it with `make refs`")
    md = read_metadata(path)
    cfg = TrialConfig.model_validate_json(md["config"])
    rec = tuple(Recorded(k, m, t) for k, m, t in read_log(path, strict=True))
    return Log(cfg, md, rec)


def case_config(log: Log, case: Case) -> TrialConfig:
    """The log's trial configuration with the case's overrides, run in-process (the NMPC emulates
    its solve latency there: deterministic)."""
    return log.config.model_copy(update={**case.overrides, "mode": "inprocess", "t0_mono_ns": 0})


@contextmanager
def settings_in_force(over: dict[str, Any]) -> Iterator[None]:
    """Tuning settings (config/*.yaml values) in force in this process for the block."""
    before = os.environ.get(SETTINGS_ENV)
    apply_settings(over)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(SETTINGS_ENV, None)
        else:
            os.environ[SETTINGS_ENV] = before
        raw_config.cache_clear()


def build(case: Case, log: Log) -> Core:
    with settings_in_force(case.settings):
        return build_core(case.process, case_config(log, case))


def run_case(c: Case, log: Log | None = None) -> Replayed:
    """Replay the recorded inputs through a fresh core of case `c`; the messages are read again for
    every replay (a core may keep references to the messages it was given). With `upstream`, the
    messages of a key come from another case's replay instead of the recording."""
    log = log if log is not None else load_log()
    core = build(c, log)
    replaced = set(c.without) | set(c.upstream)
    rec = [
        Recorded(r.key, r.msg.model_copy(deep=True), r.log_time_ns)
        for r in log.recorded
        if r.key not in replaced
    ]
    for key, name in c.upstream.items():
        # published at tick t, received then: delivered at the core's next tick
        up = run_case(case(name), log)
        rec += [
            Recorded(key, p.msg, round(p.t_s * 1e9))
            for p in up.outputs
            if p.key == key and not p.shutdown
        ]
    if c.edit is not None:
        rec = c.edit(rec)
    if c.upstream or c.edit is not None:
        rec.sort(key=lambda r: r.log_time_ns)  # stable: each key keeps its order
    out = replay(
        core,
        rec,
        log.t_end_s,
        trial_id=log.config.trial_id,
        rule=receive_rule(log.config.mode),
        frozen=c.frozen,
    )
    return Replayed(c, out, log.obstacles_s, log.t_end_s)


# -- references: JSON lines, one output per line ------------------------------------------------


def _rounded(x: Any) -> Any:
    if isinstance(x, float):
        return float(f"{x:.{REF_DIGITS}g}") if math.isfinite(x) else x
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    return x


def as_rows(outputs: list[Published]) -> list[dict[str, Any]]:
    return [
        {
            "t": round(p.t_s, 9),
            "key": p.key,
            "shutdown": p.shutdown,
            "msg": _rounded(p.msg.model_dump(mode="json")),
        }
        for p in outputs
    ]


def write_ref(case: Case, rows: list[dict[str, Any]]) -> int:
    case.ref_path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in rows)
    # the same outputs give the same bytes (no spurious diffs on `make refs`)
    data = lzma.compress(text.encode(), preset=9 | lzma.PRESET_EXTREME)
    case.ref_path.write_bytes(data)
    return len(data)


def read_ref(case: Case) -> list[dict[str, Any]]:
    if not case.ref_path.exists():
        raise FileNotFoundError(f"no reference for {case.name}: run `make refs`")
    with lzma.open(case.ref_path, "rt") as fh:
        return [json.loads(line) for line in fh]


# -- comparison ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Difference:
    key: str
    index: int  # message index within the key
    t_s: float | None
    field: str
    expected: Any
    got: Any

    def describe(self, case: str) -> str:
        at = f"t={self.t_s:.3f}s" if self.t_s is not None else "t=?"
        return (
            f"replay {case}: {self.key} message #{self.index} ({at}) field {self.field}: "
            f"expected {self.expected!r}, got {self.got!r}"
        )


def _walk(exp: Any, got: Any, path: str, case: Case) -> Iterator[tuple[str, Any, Any]]:
    if case.ignores(path):
        return
    if isinstance(exp, dict) and isinstance(got, dict):
        for k in sorted(set(exp) | set(got)):
            sub = f"{path}.{k}" if path else k
            if k not in exp or k not in got:
                if not case.ignores(sub):
                    yield sub, exp.get(k, "<absent>"), got.get(k, "<absent>")
                continue
            yield from _walk(exp[k], got[k], sub, case)
    elif isinstance(exp, list) and isinstance(got, list):
        if len(exp) != len(got):
            yield f"{path}.length", len(exp), len(got)
            return
        for i, (a, b) in enumerate(zip(exp, got, strict=True)):
            yield from _walk(a, b, f"{path}[{i}]", case)
    elif isinstance(exp, bool) or isinstance(got, bool):
        if exp is not got:
            yield path, exp, got
    elif isinstance(exp, int | float) and isinstance(got, int | float):
        if isinstance(exp, int) and isinstance(got, int):
            if exp != got:
                yield path, exp, got
        elif not case.tolerance.ok(float(got), float(exp)):
            yield path, exp, got
    elif exp != got:
        yield path, exp, got


def compare(
    case: Case, expected: list[dict[str, Any]], got: list[dict[str, Any]]
) -> list[Difference]:
    """Differences per output key: the first differing field of the first differing message, and
    a count mismatch. Keys are compared separately so that one core's outputs are judged in the
    order they were published on each key (as a subscriber sees them)."""
    diffs: list[Difference] = []
    keys = sorted({r["key"] for r in expected} | {r["key"] for r in got})
    for key in keys:
        e = [r for r in expected if r["key"] == key]
        g = [r for r in got if r["key"] == key]
        for i, (a, b) in enumerate(zip(e, g, strict=False)):
            row_a = {"t": a["t"], "shutdown": a["shutdown"], **a["msg"]}
            row_b = {"t": b["t"], "shutdown": b["shutdown"], **b["msg"]}
            first = next(_walk(row_a, row_b, "", case), None)
            if first is not None:
                diffs.append(Difference(key, i, a["t"], *first))
                break
        if len(e) != len(g):
            n = min(len(e), len(g))
            t = (e if len(e) > n else g)[n]["t"]
            diffs.append(Difference(key, n, t, "count", len(e), len(g)))
    return diffs


# -- what makes each replay meaningful ----------------------------------------------------------


def _need(cond: bool, what: str) -> list[str]:
    return [] if cond else [what]


def _vehicle(r: Replayed) -> list[str]:
    st = r.of("vehicle/state")
    events = [m.kind for m in r.of("vehicle/event")]
    s_max = max(m.s_m for m in st)
    return (
        _need(bool(r.obstacles_s) and s_max > max(r.obstacles_s) + 10.0, "every obstacle passed")
        + _need("obstacle_hit" in events, "an obstacle hit (the participant's hands off)")
        + _need("started" in events, "a started event")
        + _need(max(m.u_mps for m in st) > 15.0, "the vehicle above 15 m/s")
        + _need(max(abs(m.road_wheel_angle_rad) for m in st) > 0.02, "the wheels steered")
        + _need(_decelerated(st), "the safe stop (plan stale): a deceleration of 1 m/s or more")
    )


def _decelerated(st: list[Any]) -> bool:
    """The speed fell by 1 m/s or more somewhere (the safe stop while the plan is stale)."""
    top = 0.0
    for m in st:
        top = max(top, m.u_mps)
        if top - m.u_mps > 1.0:
            return True
    return False


def _wheel_gateway(r: Replayed) -> list[str]:
    st = r.of("wheel/state")
    return (
        _need(any(m.engaged for m in st), "the motor engaged")
        + _need(any(m.watchdog_tripped for m in st), "the watchdog tripped (no command)")
        + _need(_reengaged([m.engaged for m in st]), "engaged again after the watchdog")
        + _need(max(abs(m.tau_ff_applied_nm) for m in st) > 0.1, "feed-forward torque applied")
        + _need(max(abs(m.tau_h_nm) for m in st) > 0.3, "the participant's torque on the wheel")
        + _need(any(m.paddle_left or m.paddle_right for m in st), "a paddle pressed")
    )


def _reengaged(seen: list[bool]) -> bool:
    """True, then False, then True again."""
    first = seen.index(True) if True in seen else len(seen)
    off = seen.index(False, first) if False in seen[first:] else len(seen)
    return True in seen[off:]


def _arbiter(r: Replayed) -> list[str]:
    cmd = r.of("wheel/command")
    out = r.of("arbiter/output")
    shared = [o for c, o in zip(cmd, out, strict=True) if c.engage and o.beta < 0.9]
    flags = {f for o in out for f in o.flags}
    return (
        _need(len(shared) > 50, "shared control engaged with beta < 0.9 (adaptive, Eq. 3.2)")
        + _need(max(o.beta for o in out) == 1.0, "beta = 1 at some point")
        + _need(max(abs(o.tau_a_nm) for o in out) > 0.2, "autonomy torque")
        + _need(sum(o.plan_ok for o in out) > 0.7 * len(out), "a plan in force most of the time")
        + _need(
            {"wheel-disengaged", "plan-stale", "workload-unknown"} <= flags,
            "the wheel's drop-out, a stale plan, an unknown workload",
        )
        + _need(_reengaged([c.engage for c in cmd]), "engagement requested again after a fault")
    )


def _beta_range(r: Replayed, mode: str) -> list[str]:
    """beta of the mode: 1 without consolidation, below 0.9 at some point otherwise."""
    out = r.of("arbiter/output")
    betas = [o.beta for o in out if o.consolidation == mode]
    if len(betas) != len(out):
        return [f"every output in mode {mode}"]
    if mode == "none":
        return _need(all(b == 1.0 for b in betas), "beta = 1 throughout")
    return _need(min(betas) < 0.9, "beta below 0.9 at some point")


def _modified(r: Replayed) -> list[str]:
    out = r.of("arbiter/output")
    live = [o for o in out if o.workload_ok and o.e is not None]
    return (
        _beta_range(r, "modified")
        + _need(any("workload-unknown" in o.flags for o in out), "the estimator calibrating")
        + _need(len(live) > 100, "a second of live estimates")
        + _need(any(o.e < 0.9 for o in live), "the eyes off the road (e < 0.9)")
    )


def _speed_limit(r: Replayed) -> list[str]:
    lim = r.of("autonomy/speed_limit")
    live = [m.speed_max_mps for m in lim if not m.fallback]
    return _need(len(live) > 100, "the adaptive speed limit in force") + _need(
        bool(live) and max(live) - min(live) > 2.0, "the speed limit responding to the torque"
    )


def _plan_gap(r: Replayed, min_gap_s: float) -> bool:
    """No plan for `min_gap_s` at some point after the first (no vehicle state)."""
    t = [p.t_s for p in r.outputs if p.key == "autonomy/plan"]
    return any(b - a >= min_gap_s for a, b in pairwise(t))


def _autonomy_geometric(r: Replayed) -> list[str]:
    plans = r.of("autonomy/plan")
    return (
        _speed_limit(r)
        + _need(sum(p.status == "ok" for p in plans) > 100, "more than 100 geometric plans")
        + _need(_plan_gap(r, 0.3), "no plan while the vehicle state is stale")
    )


def _autonomy_nmpc(r: Replayed) -> list[str]:
    plans = r.of("autonomy/plan")
    ok = [p for p in plans if p.status == "ok" and "ipopt" in p.solver]
    return (
        _speed_limit(r)
        + _need(len(ok) > 50, "more than 50 IPOPT plans")
        + _need(all(p.iterations > 0 for p in ok), "the solver iterated")
    )


def _torque(r: Replayed, floor: float) -> list[str]:
    tq = r.of("driver/torque")
    return _need(max(abs(m.tau_h_nm) for m in tq) > floor, f"|tau_h| above {floor} Nm")


def _hands_off(r: Replayed) -> list[str]:
    tq = r.of("driver/torque")
    return _need(
        len(tq) > 90 * r.duration_s and all(m.tau_h_nm == 0.0 and not m.hands_on for m in tq),
        "hands off throughout, at 100 Hz",
    )


def _participant(r: Replayed) -> list[str]:
    gaze = r.of("eyes/gaze")
    return (
        _torque(r, 0.3)
        + _need(len(gaze) > 25 * r.duration_s, "eye-tracker samples at 30 Hz")
        + _need(len(r.of("surveillance/response")) >= 3, "at least three answers")
        + _need(any(m.pedal > 0 for m in r.of("driver/torque")), "the pedal pressed")
    )


def _workload_known(r: Replayed) -> list[str]:
    est = r.of("workload/estimate")
    return _need(
        len(est) > 9 * r.duration_s and all(e.state == "ok" and e.w == 65.0 for e in est),
        "w = 65 at 10 Hz",
    )


def _workload_estimator(r: Replayed) -> list[str]:
    states = [e.state for e in r.of("workload/estimate")]
    return (
        _need("calibrating" in states, "the pupil baseline measured")
        + _need("no-eye-data" in states, "the gaze stream lost (the participant frozen)")
        + _need(states.count("ok") >= 20, "at least 2 s of live estimates")
    )


#: a tracker keeps its own clock: its timestamps (t_device_s) start far from the trial's 0; it
#: delivers every 40th sample twice; restarted at 25 s, its clock starts again 1000 s earlier
TRACKER_EPOCH_S = 5000.0
TRACKER_RESTART_S = 25.0
TRACKER_RESTART_BACK_S = 1000.0


def _tracker_clock(rec: list[Recorded]) -> list[Recorded]:
    out = []
    n = 0
    for r in rec:
        msg = r.msg
        if r.key == "eyes/gaze":
            assert isinstance(msg, GazeSample)
            t = msg.t_device_s + TRACKER_EPOCH_S
            if r.log_time_ns >= TRACKER_RESTART_S * 1e9:
                t -= TRACKER_RESTART_BACK_S
            msg = msg.model_copy(update={"t_device_s": t})
            n += 1
            if n % 40 == 0:  # delivered again 1 ms later
                out.append(Recorded(r.key, msg, r.log_time_ns))
                out.append(Recorded(r.key, msg.model_copy(), r.log_time_ns + 1_000_000))
                continue
        out.append(Recorded(r.key, msg, r.log_time_ns))
    return out


def _workload_baseline(r: Replayed) -> list[str]:
    """With the session's pupil baseline: live estimates once the 4 s window has filled, no
    30 s calibration."""
    est = [(p.t_s, p.msg.state) for p in r.outputs if p.key == "workload/estimate"]
    first_ok = next((t for t, st in est if st == "ok"), None)
    return _need(
        first_ok is not None and first_ok < 6.0, "live estimates within 6 s (no calibration)"
    ) + _need(any(st == "no-eye-data" for _, st in est), "the gaze stream lost")


def _workload_known_low(r: Replayed) -> list[str]:
    est = r.of("workload/estimate")
    return _need(
        bool(est) and all(e.w == 20.0 and e.p_high == 0.0 for e in est),
        "w = 20: p_high held at 0",
    )


def _surveillance(r: Replayed) -> list[str]:
    out = r.of("surveillance/outcome")
    return (
        _need(any(o.answer is not None and o.correct for o in out), "a correct answer scored")
        + _need(any(o.timed_out for o in out), "a set timed out")
        + _need({o.urgency for o in out} >= {"high", "low"}, "both paces of the schedule")
        + _need(len(r.of("surveillance/screen")) >= 5, "at least five sets shown")
    )


def _lapses(r: Replayed) -> list[str]:
    return _need(len(r.of("surveillance/response")) >= 3, "at least three answers")


def _wrong_answers(r: Replayed) -> list[str]:
    out = [o for o in r.of("surveillance/outcome") if o.answer is not None]
    return _need(any(o.correct for o in out), "a correct answer scored") + _need(
        any(not o.correct for o in out), "a wrong answer scored"
    )


def _idle(r: Replayed) -> list[str]:
    sets = r.of("surveillance/set")
    return _need(
        len(sets) >= r.duration_s - 2 and all(m.phase == "idle" for m in sets),
        "the idle screen re-sent once a second",
    ) + _need(not r.of("surveillance/outcome"), "nothing scored")


def _paddle_answers(r: Replayed) -> list[str]:
    out = r.of("surveillance/outcome")
    paddle = [o for o in out if o.answer_input == "paddle"]
    return _need(
        len(paddle) >= 2 and any(o.correct for o in paddle), "answers on the paddles scored"
    )


# -- faults the recorded trial did not have (Case.edit, Case.frozen) --------------------------


def _stamped(msg: Message, t_s: float, source: str, seq: int) -> Recorded:
    stamp(msg, seq=seq, t_sim_s=t_s, t_mono_ns=round(t_s * 1e9), trial_id="replay", source=source)
    return Recorded("", msg, round(t_s * 1e9))


def _added(key: str, source: str, items: Sequence[tuple[float, Message]]) -> list[Recorded]:
    """Messages of `key` published by `source` at the given times (stamped as on the bus)."""
    out = []
    for n, (t_s, msg) in enumerate(items, start=1):
        r = _stamped(msg, t_s, source, n)
        out.append(Recorded(key, r.msg, r.log_time_ns))
    return out


def _within(r: Recorded, a: float, b: float) -> bool:
    return a * 1e9 <= r.log_time_ns < b * 1e9


#: the emergency stop pressed at 13.5 s (repeated at 1 Hz while active) and released at 14.5 s;
#: the recorded arbiter knew nothing of it and kept asking for engagement, so the gateway stays
#: released until the resume at 15.5 s (the arbiter's fresh rising edge: 0.1 s of engage False)
ESTOP_S = (13.5, 14.5)
RESUME_S = (15.5, 15.6)
#: the gateway's own process frozen: a late frame (50 ms, under the G29 effect's 100 ms) and a
#: lapse of the device's output (300 ms)
GATEWAY_FROZEN_S = ((2.5, 2.55), (6.0, 6.3))
#: a faulty arbiter: commands of -6 Nm then +6 Nm (beyond the 2.5 Nm limit, swinging through 0),
#: then exactly 0, then +-0.3 Nm with the sign flipping every 10 ms (a chattering command)
WILD_COMMANDS_S = (20.0, 20.5, 21.0)
CHATTER_S = (21.3, 21.6)
CHATTER_NM = 0.3
ZERO_S = (21.0, 21.3)
#: a release (engage False), then the arbiter silent for 0.2 s (the watchdog), then engage True
#: again without a new release: the fault needs a fresh rising edge of its own
RELEASE_GAP_S = (33.0, 33.1, 33.3)
#: the participant overpowers the motor: 5 Nm of hand torque (above the 3.5 Nm allowance)
OVERRIDE_S = (29.0, 29.4)
OVERRIDE_NM = 5.0


def _gateway_faults(rec: list[Recorded]) -> list[Recorded]:
    a, b = ESTOP_S
    stops = [(a, EmergencyStop(header=unstamped(), active=True, reason="replay"))]
    stops += [(a + 0.5, EmergencyStop(header=unstamped(), active=True, reason="replay"))]
    stops += [(b, EmergencyStop(header=unstamped(), active=False, reason="released"))]
    w0, w1, w2 = WILD_COMMANDS_S
    o0, o1 = OVERRIDE_S
    g0, g1, g2 = RELEASE_GAP_S
    out = []
    for r in rec:
        msg = r.msg
        if r.key == "wheel/command" and _within(r, g1, g2):
            continue  # the arbiter silent
        if r.key == "wheel/command" and _within(r, g0, g1):
            assert isinstance(msg, WheelCommand)
            msg = msg.model_copy(update={"engage": False})
        elif r.key == "wheel/command" and _within(r, *CHATTER_S):
            assert isinstance(msg, WheelCommand)
            # the sign flips every 10 ms (each tick's latest command has the other sign)
            msg = msg.model_copy(
                update={"tau_ff_nm": CHATTER_NM * (-1) ** (r.log_time_ns // 10_000_000)}
            )
        elif r.key == "wheel/command" and _within(r, *ZERO_S):
            assert isinstance(msg, WheelCommand)
            msg = msg.model_copy(update={"tau_ff_nm": 0.0})
        elif r.key == "wheel/command" and _within(r, w0, w2):
            assert isinstance(msg, WheelCommand)
            msg = msg.model_copy(update={"tau_ff_nm": -6.0 if _within(r, w0, w1) else 6.0})
        elif r.key == "wheel/command" and _within(r, *RESUME_S):
            assert isinstance(msg, WheelCommand)
            msg = msg.model_copy(update={"engage": False})
        elif r.key == "driver/torque" and _within(r, o0, o1):
            assert isinstance(msg, HumanTorque)
            msg = msg.model_copy(
                update={"tau_h_nm": OVERRIDE_NM, "hands_on": True, "arm_stiffness_nm_per_rad": 0.0}
            )
        out.append(Recorded(r.key, msg, r.log_time_ns))
    return out + _added("system/estop", "experimenter_api", stops)


#: the supervisor's heartbeat (5 Hz) until 15 s, then none: it is hung or gone
SUPERVISOR_UNTIL_S = 15.0


def _supervisor_lost(rec: list[Recorded]) -> list[Recorded]:
    n = int(SUPERVISOR_UNTIL_S / 0.2)
    beats: list[tuple[float, Message]] = [
        (0.1 + 0.2 * i, Heartbeat(header=unstamped(), process=SUPERVISOR, pid=1)) for i in range(n)
    ]
    # another process beats on: only the supervisor's heartbeat keeps the torque path going
    others: list[tuple[float, Message]] = [
        (0.15 + 0.2 * i, Heartbeat(header=unstamped(), process="arbiter", pid=2))
        for i in range(int(30.0 / 0.2))
    ]
    return (
        rec
        + _added("system/heartbeat", SUPERVISOR, beats)
        + _added("system/heartbeat", "arbiter", others)
    )


def _states_in(r: Replayed, a: float, b: float) -> list[Any]:
    return [
        p.msg for p in r.outputs if p.key == "wheel/state" and not p.shutdown and a <= p.t_s < b
    ]


def _max_step(states: list[Any]) -> float:
    return max(
        (abs(y.tau_ff_applied_nm - x.tau_ff_applied_nm) for x, y in pairwise(states)), default=0.0
    )


def _sign_changes(states: list[Any]) -> int:
    v = [s.tau_ff_applied_nm for s in states if s.tau_ff_applied_nm != 0.0]
    return sum((a < 0.0) != (b < 0.0) for a, b in pairwise(v))


def _gateway_faults_check(r: Replayed) -> list[str]:
    a, b = ESTOP_S
    during = _states_in(r, a + 0.011, b)
    held = _states_in(r, b, RESUME_S[0])
    after = _states_in(r, RESUME_S[1], RESUME_S[1] + 1.0)
    t_frozen = [p.t_s for p in r.outputs if p.key == "wheel/state"]
    gaps = [y - x for x, y in pairwise(t_frozen)]
    w0, _, w2 = WILD_COMMANDS_S
    wild = _states_in(r, w0, w2 + 0.5)
    o0, o1 = OVERRIDE_S
    over = _states_in(r, o0 + 0.3, o1)
    chatter = _states_in(r, CHATTER_S[0] + 0.1, CHATTER_S[1])
    zero = _states_in(r, ZERO_S[0] + 0.15, ZERO_S[1])
    gap_after = _states_in(r, RELEASE_GAP_S[2], RELEASE_GAP_S[2] + 2.0)
    lapse = _states_in(r, GATEWAY_FROZEN_S[1][1], GATEWAY_FROZEN_S[1][1] + 0.011)
    before_lapse = _states_in(r, GATEWAY_FROZEN_S[1][0] - 0.011, GATEWAY_FROZEN_S[1][0])
    return (
        _need(
            bool(during) and all(s.estop and s.tau_ff_applied_nm == 0.0 for s in during),
            "the emergency stop: exactly zero torque while it is active",
        )
        + _need(
            bool(held) and not any(s.engaged for s in held),
            "released until a fresh rising edge after the stop (engage True all along)",
        )
        + _need(any(s.engaged for s in after), "engaged again on the resume's rising edge")
        + _need(sum(g > 0.04 for g in gaps) == 2, "the gateway's process frozen twice (no states)")
        + _need(
            bool(before_lapse) and abs(before_lapse[0].tau_ff_applied_nm) > 0.25,
            "torque applied when the device's output lapsed",
        )
        + _need(
            bool(lapse) and abs(lapse[0].tau_ff_applied_nm) <= 0.2 + 1e-9,
            "after the lapse the output rises again from zero (0.2 Nm in one frame)",
        )
        + _need(
            bool(wild) and max(abs(s.tau_ff_applied_nm) for s in wild) == 2.5,
            "a faulty arbiter's 6 Nm held at the 2.5 Nm limit",
        )
        + _need(
            bool(wild)
            and min(s.tau_ff_applied_nm for s in wild) < -2.0
            and max(s.tau_ff_applied_nm for s in wild) > 2.0,
            "both signs of the faulty commands reached (a swing through zero)",
        )
        + _need(_max_step(wild) <= 0.25 + 1e-9, "the rate limits over the swing")
        + _need(
            _sign_changes(chatter) >= 10 and _max_step(chatter) <= 0.25 + 1e-9,
            "a chattering command through zero (each new side from 0 at the rate up)",
        )
        + _need(
            bool(zero) and all(s.engaged and s.tau_ff_applied_nm == 0.0 for s in zero),
            "a command of exactly 0 Nm while engaged",
        )
        + _need(
            bool(gap_after) and not any(s.engaged for s in gap_after),
            "a release, a silent arbiter, engage True again: still released (the fault's edge)",
        )
        + _need(
            bool(over) and all(s.tau_ff_applied_nm == 0.0 and s.engaged for s in over),
            "the motor winds down to zero while the participant overpowers it (still engaged)",
        )
    )


def _supervisor_lost_check(r: Replayed) -> list[str]:
    st = [p for p in r.outputs if p.key == "wheel/state" and not p.shutdown]
    lost_at = SUPERVISOR_UNTIL_S - 0.1 + 1.0  # the last beat at 14.9 s, lost 1 s later
    after = [p.msg for p in st if p.t_s > lost_at + 0.011]
    before = [p.msg for p in st if 5.0 < p.t_s < SUPERVISOR_UNTIL_S]
    end = st[-1].t_s if st else 0.0
    return (
        _need(any(s.engaged for s in before), "engaged while the supervisor beats")
        + _need(
            bool(after) and all(s.tau_ff_applied_nm == 0.0 and not s.engaged for s in after),
            "zero torque once the supervisor's heartbeat is lost",
        )
        + _need(lost_at + 0.15 < end < lost_at + 0.3, "the process ends 0.2 s after the loss")
    )


#: the arbiter at the extremes of Eq. 3.2/3.4 and its limits: the participant takes over (1.2 Nm
#: on the wheel: beta falls to its floor s1), an over- then an under-loaded participant with the
#: eyes off the road (|w - 50| > 25: s1's upper half, Eq. 3.4's added assistance), a faulty plan
#: 0.4 rad off to each side in turn (tau_a and the PID's integral at their limits), the wheel's
#: state missing for 0.4 s just after the wheel dropped out (the watchdog trip at 4.3 s)
TAKEOVER_S = (14.0, 15.0)
TAKEOVER_NM = 1.2
OVERLOAD_S = (16.0, 18.0, 19.0)
PLAN_OFF_S = (29.5, 30.5, 31.5)  # 0.4 rad to one side, then to the other
PLAN_OFF_RAD = 0.4
WHEEL_GAP_S = (4.5, 4.9)
#: and the wheel's torque sensor lost for 0.2 s (its states flagged invalid): the torque path
#: waits for a resume
SENSOR_LOST_S = (34.0, 34.2)


def _arbiter_extremes(rec: list[Recorded]) -> list[Recorded]:
    o0, o1, o2 = OVERLOAD_S
    out = []
    for r in rec:
        msg = r.msg
        if r.key == "wheel/state" and _within(r, *WHEEL_GAP_S):
            continue
        if r.key == "wheel/state" and _within(r, *SENSOR_LOST_S):
            assert isinstance(msg, WheelState)
            msg = msg.model_copy(update={"header": msg.header.model_copy(update={"valid": False})})
        elif r.key == "wheel/state" and _within(r, *TAKEOVER_S):
            assert isinstance(msg, WheelState)
            msg = msg.model_copy(update={"tau_h_nm": TAKEOVER_NM})
        elif r.key == "workload/estimate" and _within(r, o0, o2):
            assert isinstance(msg, WorkloadEstimate)
            w, e = (90.0, 0.4) if _within(r, o0, o1) else (10.0, 0.6)
            msg = msg.model_copy(update={"w": w, "e": e})
        elif r.key == "autonomy/plan" and _within(r, PLAN_OFF_S[0], PLAN_OFF_S[2]):
            assert isinstance(msg, AutonomyPlan)
            off = PLAN_OFF_RAD if _within(r, PLAN_OFF_S[0], PLAN_OFF_S[1]) else -PLAN_OFF_RAD
            msg = msg.model_copy(update={"delta_a_rad": [d + off for d in msg.delta_a_rad]})
        out.append(Recorded(r.key, msg, r.log_time_ns))
    return out


def _outputs_in(r: Replayed, a: float, b: float) -> list[Any]:
    return [p.msg for p in r.outputs if p.key == "arbiter/output" and a <= p.t_s < b]


def _arbiter_extremes_check(r: Replayed) -> list[str]:
    take = _outputs_in(r, TAKEOVER_S[0] + 0.5, TAKEOVER_S[1])
    over = _outputs_in(r, OVERLOAD_S[0] + 0.2, OVERLOAD_S[1])
    under = _outputs_in(r, OVERLOAD_S[1] + 0.2, OVERLOAD_S[2])
    off = _outputs_in(r, PLAN_OFF_S[0], PLAN_OFF_S[1])
    off_other = _outputs_in(r, PLAN_OFF_S[1], PLAN_OFF_S[2])
    gap = _outputs_in(r, WHEEL_GAP_S[0] + 0.3, WHEEL_GAP_S[1])
    return (
        _beta_range(r, "modified")
        + _need(
            bool(take) and all(o.tau_hat > 0.31 for o in take) and min(o.beta for o in take) < 0.5,
            "the participant's takeover: tau_hat past s2's midpoint, beta near its floor",
        )
        + _need(
            bool(over) and all(o.w == 90.0 and o.e == 0.4 for o in over),
            "an over-loaded participant, eyes off the road",
        )
        + _need(bool(under) and all(o.w == 10.0 for o in under), "an under-loaded participant")
        + _need(
            bool(over) and max(o.beta for o in over) > 1.0,
            "Eq. 3.4's added assistance above 1 (eyes off the road, |w - 50| = 40)",
        )
        + _need(
            bool(off) and max(o.tau_a_nm for o in off) == 2.5,
            "a plan 0.4 rad off: tau_a held at its +2.5 Nm limit",
        )
        + _need(
            bool(off_other) and min(o.tau_a_nm for o in off_other) == -2.5,
            "then 0.4 rad off to the other side: tau_a held at -2.5 Nm",
        )
        + _need(
            bool(gap) and all("wheel-stale" in o.flags for o in gap),
            "the wheel's state missing after its drop-out",
        )
        + _need(
            any("torque-sensor-lost" in o.flags for o in _outputs_in(r, SENSOR_LOST_S[0], 36.0)),
            "the torque sensor lost: the torque path waits for a resume",
        )
    )


#: the arbiter's process started 5 s into the trial (a restart): no engagement until a resume
LATE_START_S = ((0.0, 5.0),)


def _arbiter_late_start(r: Replayed) -> list[str]:
    out = r.of("arbiter/output")
    return _need(
        bool(out) and "arbiter-restarted" in out[0].flags and "awaiting-resume" in out[0].flags,
        "a restart noticed: awaiting a resume",
    ) + _need(r.outputs[0].t_s >= 5.0, "nothing before its start")


def _arbiter_supervisor_lost_check(r: Replayed) -> list[str]:
    cmd = [p for p in r.outputs if p.key == "wheel/command" and not p.shutdown]
    lost_at = SUPERVISOR_UNTIL_S - 0.1 + 1.0
    end = cmd[-1].t_s if cmd else 0.0
    return (
        _need(any(p.msg.engage for p in cmd if p.t_s < SUPERVISOR_UNTIL_S), "engaged before")
        + _need(bool(cmd) and not cmd[-1].msg.engage, "no engagement once the supervisor is lost")
        + _need(lost_at < end < lost_at + 0.05, "the process ends at the loss")
    )


#: the preview driver far off its path: the vehicle slow (5 m/s: the 8 m minimum preview) and
#: its heading 1.5 rad to the left, to the right, to the left and to the right again of the
#: road's (its pure pursuit asks beyond the 30 deg road-wheel limit each way); the wheel where
#: the driver wants it the first two times (at the limit: the arm's torque then shows the
#: limit), far from it the last two (the arm's torque at its strength each way)
YAW_OFF_S = (10.0, 10.5, 11.0, 11.5, 12.0)
YAW_OFF_RAD = 1.5


def _driver_extremes(rec: list[Recorded]) -> list[Recorded]:
    y0, y1, y2, y3, y4 = YAW_OFF_S
    st = load_params("steering", SteeringParams)
    at_limit = math.radians(st.road_wheel_limit_deg) * st.steering_ratio
    out = []
    for r in rec:
        msg = r.msg
        if r.key == "vehicle/state" and _within(r, y0, y4):
            assert isinstance(msg, VehicleState)
            left = _within(r, y0, y1) or _within(r, y2, y3)
            off = YAW_OFF_RAD if left else -YAW_OFF_RAD
            msg = msg.model_copy(update={"yaw_rad": msg.yaw_rad + off, "u_mps": 5.0})
        elif r.key == "wheel/state" and _within(r, y0, y2):
            assert isinstance(msg, WheelState)
            sign = -1.0 if _within(r, y0, y1) else 1.0
            msg = msg.model_copy(update={"angle_rad": sign * at_limit, "rate_radps": 0.0})
        out.append(Recorded(r.key, msg, r.log_time_ns))
    return out


def _driver_extremes_check(r: Replayed) -> list[str]:
    lim = 4.0  # config/driver.yaml preview.torque_max_nm
    y0, y1, y2, y3, y4 = YAW_OFF_S

    def torques(a: float, b: float) -> list[float]:
        return [p.msg.tau_h_nm for p in r.outputs if p.key == "driver/torque"
                and a + 0.05 <= p.t_s < b]  # fmt: skip

    at_limit = torques(y0, y1) + torques(y1, y2)
    far = torques(y2, y3) + torques(y3, y4)
    return (
        _torque(r, 0.3)
        + _need(
            bool(at_limit) and max(abs(t) for t in at_limit) < 0.01,
            "no torque with the wheel at the limit the driver asks for (each way)",
        )
        + _need(
            bool(far) and max(far) == lim and min(far) == -lim,
            "the arm's torque at its strength each way",
        )
    )


#: the vehicle steered off the road and one obstacle on the track: the hand wheel at +0.8 rad
#: for 0.7 s then -0.8 rad for 0.7 s (a swerve: wheels lift off, the car leaves the road); then
#: no plan from 22 s on (the autonomy gone for good: the safe stop down to a standstill)
SWERVE_S = (20.0, 20.7, 21.4)
SWERVE_RAD = 0.8
NO_PLAN_FROM_S = 22.0


def _vehicle_swerve(rec: list[Recorded]) -> list[Recorded]:
    a, b, c = SWERVE_S
    out = []
    for r in rec:
        msg = r.msg
        if r.key == "autonomy/plan" and r.log_time_ns >= NO_PLAN_FROM_S * 1e9:
            continue
        if r.key == "wheel/state" and _within(r, a, c):
            assert isinstance(msg, WheelState)
            ang = SWERVE_RAD if _within(r, a, b) else -SWERVE_RAD
            msg = msg.model_copy(update={"angle_rad": ang})
        out.append(Recorded(r.key, msg, r.log_time_ns))
    return out


def _vehicle_swerve_check(r: Replayed) -> list[str]:
    events = [m.kind for m in r.of("vehicle/event")]
    return (
        _need("liftoff" in events, "wheels lifting off in the swerve")
        + _need("off_road" in events, "off the road")
        + _need(r.of("vehicle/state")[-1].u_mps < 0.5, "a standstill in the safe stop (no plan)")
        + _need(events.count("obstacle_hit") <= 1, "at most the one obstacle hit")
    )


#: the participant's own process frozen 0.4 s: its eye tracker's clock catches up afterwards
PARTICIPANT_FROZEN_S = ((12.0, 12.4),)


def _participant_frozen(r: Replayed) -> list[str]:
    t = [p.t_s for p in r.outputs if p.key == "eyes/gaze"]
    gaps = [b - a for a, b in pairwise(t)]
    after = [x for x in t if 12.4 <= x < 14.4]
    return (
        _torque(r, 0.3)
        + _need(any(g >= 0.35 for g in gaps), "no gaze sample while frozen")
        + _need(55 <= len(after) <= 65, "30 Hz again at once after it (no burst, no lag)")
    )


def _arbiter_case(name: str, check: Callable[[Replayed], list[str]], **kw: Any) -> Case:
    """A case of the arbiter's core (its consolidation module mutated with it)."""
    return Case(name, "arbiter", "services.arbiter.core", check,
                delegates=("services.arbiter.consolidation",), **kw)  # fmt: skip


def _gateway_case(name: str, check: Callable[[Replayed], list[str]], **kw: Any) -> Case:
    """A case of the wheel gateway's core (its torque envelope mutated with it)."""
    return Case(name, "wheel_gateway", "services.wheel_gateway.core", check,
                delegates=("services.wheel_gateway.envelope",), **kw)  # fmt: skip


CASES: tuple[Case, ...] = (
    Case("vehicle", "vehicle", "services.vehicle.core", _vehicle),
    Case(
        "vehicle-swerve",
        "vehicle",
        "services.vehicle.core",
        _vehicle_swerve_check,
        overrides={"obstacle_count": 1},
        edit=_vehicle_swerve,
    ),
    _gateway_case("wheel_gateway", _wheel_gateway),
    # faults the recorded trial had not: the emergency stop, the gateway's own process frozen (a
    # late frame, a lapse of the device's output), a faulty arbiter's commands beyond the limit,
    # the participant overpowering the motor
    _gateway_case(
        "wheel_gateway-faults",
        _gateway_faults_check,
        edit=_gateway_faults,
        frozen=GATEWAY_FROZEN_S,
    ),
    # the supervisor's heartbeat stops: torque to zero, then the process ends
    _gateway_case("wheel_gateway-supervisor-lost", _supervisor_lost_check, edit=_supervisor_lost),
    _arbiter_case("arbiter", _arbiter),
    _arbiter_case(
        "arbiter-extremes",
        _arbiter_extremes_check,
        overrides={"consolidation": "modified"},
        edit=_arbiter_extremes,
    ),
    _arbiter_case("arbiter-late-start", _arbiter_late_start, frozen=LATE_START_S),
    # the supervisor's heartbeat stops: no engagement, no torque, the process ends
    _arbiter_case(
        "arbiter-supervisor-lost",
        _arbiter_supervisor_lost_check,
        edit=_supervisor_lost,
    ),
    # the other consolidation modes on the same inputs (the trial ran adaptive)
    # Eq. 3.4 needs the eyes: its workload is the live estimator's, replayed on the recorded gaze
    _arbiter_case(
        "arbiter-modified",
        _modified,
        overrides={"consolidation": "modified"},
        upstream={"workload/estimate": "workload-estimator"},
    ),
    _arbiter_case(
        "arbiter-torque-adaptive",
        lambda r: _beta_range(r, "torque-adaptive"),
        overrides={"consolidation": "torque-adaptive"},
    ),
    _arbiter_case(
        "arbiter-none",
        lambda r: _beta_range(r, "none"),
        overrides={"consolidation": "none"},
    ),
    Case(
        "autonomy-geometric",
        "autonomy",
        "services.autonomy.core",
        _autonomy_geometric,
        overrides={"autonomy": "geometric"},
        ignored=("solve_time_ms",),
    ),
    Case(
        "autonomy-nmpc",
        "autonomy",
        "services.autonomy.core",
        _autonomy_nmpc,
        overrides={"autonomy": "nmpc"},
        # an interior-point solve: looser than the closed-form cores
        tolerance=Tolerance(rel=1e-5, abs=1e-7),
        ignored=("solve_time_ms",),
        # IPOPT's wall-clock budget lifted: with it a solve's outcome (and whether a failed warm
        # start is retried cold) depends on the machine's load, not only on the inputs
        settings=NMPC_DETERMINISTIC,
    ),
    # the NMPC's solve latency drawn from samples (the other emulated source): its executor's
    # latency estimate is then the shortest sample
    Case(
        "autonomy-nmpc-samples",
        "autonomy",
        "services.autonomy.core",
        _autonomy_nmpc,
        overrides={"autonomy": "nmpc"},
        tolerance=Tolerance(rel=1e-5, abs=1e-7),
        ignored=("solve_time_ms",),
        settings={
            "nmpc": {
                **NMPC_DETERMINISTIC["nmpc"],
                "receding": {"latency_source": "samples", "latency_samples_s": [0.15, 0.3]},
            }
        },
    ),
    Case(
        "driver-preview",
        "driver",
        "services.driver.core",
        lambda r: _torque(r, 0.3),
        overrides={"driver": "preview"},
    ),
    Case(
        "driver-preview-extremes",
        "driver",
        "services.driver.core",
        _driver_extremes_check,
        overrides={"driver": "preview"},
        edit=_driver_extremes,
    ),
    Case(
        "driver-hands-off",
        "driver",
        "services.driver.core",
        _hands_off,
        overrides={"driver": "hands-off"},
    ),
    Case(
        "participant",
        "participant",
        "services.participant.core",
        _participant,
        overrides={"driver": "model"},
    ),
    Case(
        "participant-frozen",
        "participant",
        "services.participant.core",
        _participant_frozen,
        overrides={"driver": "model"},
        frozen=PARTICIPANT_FROZEN_S,
    ),
    # the same participant with every other answer on the wrong paddle (lapse rate 0.5, the
    # model's maximum): the answers that surveillance-lapses scores
    Case(
        "participant-lapses",
        "participant",
        "services.participant.core",
        _lapses,
        overrides={"driver": "model"},
        settings={"participant": {"surveillance": {"lapse_rate": 0.5}}},
    ),
    Case(
        "workload-known",
        "workload",
        "services.workload.known",
        _workload_known,
        overrides={"workload": "known:65"},
    ),
    Case(
        "workload-estimator",
        "workload",
        "services.workload.core",
        _workload_estimator,
        overrides={"workload": "estimator"},
        delegates=("services.workload.estimator",),
        edit=_tracker_clock,
    ),
    # the session's pupil baseline step done (TrialConfig.pupil_baseline): the recorded
    # participant's mean pupils over its first 30 s of gaze, what the in-trial fallback measures
    Case(
        "workload-estimator-baseline",
        "workload",
        "services.workload.core",
        _workload_baseline,
        overrides={
            "workload": "estimator",
            "pupil_baseline": PupilBaselineMm(left_mm=4.258, right_mm=4.183, n_samples=773),
        },
        delegates=("services.workload.estimator",),
        edit=_tracker_clock,
    ),
    Case(
        "workload-known-low",
        "workload",
        "services.workload.known",
        _workload_known_low,
        overrides={"workload": "known:20"},
    ),
    Case("surveillance", "surveillance", "services.surveillance.core", _surveillance),
    # the task off (urgency none): the idle screen's heartbeat
    Case(
        "surveillance-idle",
        "surveillance",
        "services.surveillance.core",
        _idle,
        overrides={"urgency": "none", "pace_schedule": []},
    ),
    # answers from the wheel's paddles alone (the simulated participant also sends each answer as
    # a message, and the task keeps the first of the two)
    Case(
        "surveillance-paddles",
        "surveillance",
        "services.surveillance.core",
        _paddle_answers,
        without=("surveillance/response",),
    ),
    # wrong answers scored: the recorded participant (d' 3.5 to 6, lapse rate 0.01) answered
    # every set it answered right; the answers here are participant-lapses' (its paddles, in the
    # recorded wheel state, are the recorded participant's and are withheld)
    Case(
        "surveillance-lapses",
        "surveillance",
        "services.surveillance.core",
        _wrong_answers,
        without=("wheel/state",),
        upstream={"surveillance/response": "participant-lapses"},
    ),
)


def case(name: str) -> Case:
    for c in CASES:
        if c.name == name:
            return c
    raise KeyError(f"no replay case {name!r}; known: {[c.name for c in CASES]}")


def input_keys() -> tuple[str, ...]:
    """Every key some case's core reads: what the committed log keeps of the recorded trial."""
    log_cfg = RECORD_CONFIG
    keys: set[str] = set()
    for c in CASES:
        cfg = log_cfg.model_copy(update={**c.overrides, "mode": "inprocess"})
        keys |= set(build_core(c.process, cfg).inputs)
    return tuple(sorted(keys))
