"""Per-trial measures of spec section 6, computed from a trial's log.

Recorded human trials and simulated ones share this one code path: ``compute_metrics(path)``
reads the MCAP log (``masc.runtime.mcaplog``), ``compute_metrics_from_messages`` takes the same
``(key, message, log_time_ns)`` stream from anywhere (a live runner, a test).

Definitions (docs/log_format.md and docs/analysis.md give the full text):

- Trial window: from the ``started`` event (else the first ``vehicle/state``) to the ``finished``
  event (else the last state); states with ``s_m`` beyond the track length are left out.
  Samples are the 100 Hz ``vehicle/state`` messages, in simulated time ``header.t_sim_s``.
- Obstacle-avoidance stage (spec section 6: "the periods when the vehicle deviates at least 1 m
  from the centre line while avoiding an obstacle"): an *excursion* is a maximal run of
  consecutive state samples with ``|lateral_error_m| >= 1 m``. An excursion belongs to the
  obstacle-avoidance stage when its station span ``[s_first, s_last]`` overlaps the window
  ``[s_k - 50 m, s_k + 30 m]`` of some obstacle station ``s_k``. Every other sample of the
  trial window is the lane-keeping stage (including excursions far from any obstacle, e.g.
  drift under a biased autonomy).
- ``tau_h`` of a state sample: the ``wheel/state.tau_h_nm`` nearest in simulated time, if
  within 50 ms (the wheel-state deadline of the topic table); else the sample has no torque and
  is left out of the torque means.
- Means over an empty stage (no obstacles, or no excursion) are ``None`` (JSON null), never NaN.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import schemas
from masc.runtime import mcaplog

#: Spec section 6: the obstacle-avoidance stage starts at a deviation of at least 1 m.
AVOIDANCE_THRESHOLD_M = 1.0
#: An excursion counts as avoiding obstacle k when it overlaps [s_k - before, s_k + after].
#: 50 m before: a driver starts an evasive manoeuvre about 2-4 s ahead of an obstacle at the
#: study speeds of 12.5-22.5 m/s (spec section 4); 30 m after: the return to the centre line.
#: An excursion that actually clears an obstacle always contains its station (clearing a 0.6 m
#: radius obstacle needs > 1 m of deviation), so the window matters only at its ends.
AVOIDANCE_WINDOW_BEFORE_M = 50.0
AVOIDANCE_WINDOW_AFTER_M = 30.0
#: Wheel-state deadline of schemas.TOPICS["wheel/state"]: a torque older than this is no pair.
TORQUE_PAIR_TOLERANCE_S = 0.05
#: A gap between state samples longer than this (10 periods at 100 Hz, the topic table's stale
#: time) counts only this long towards lift-off time.
MAX_SAMPLE_DT_S = 0.1

#: Keys of metrics.json, in order.
METRIC_KEYS = (
    "completed",
    "lane_keeping_error_m",
    "lane_keeping_torque_nm",
    "emergency_deviation_m",
    "obstacle_avoidance_torque_nm",
    "mission_duration_s",
    "obstacles_hit",
    "liftoff_s",
    "rollover",
    "detection_accuracy_pct",
    "faults",
)

#: Measures also computed per urgency level of a trial with a pace schedule (Experiment 2: the
#: two halves of the track), as ``<key>_urgency_high`` and ``<key>_urgency_low``.
PART_METRIC_KEYS = (
    "lane_keeping_error_m",
    "lane_keeping_torque_nm",
    "emergency_deviation_m",
    "obstacle_avoidance_torque_nm",
    "mission_duration_s",
    "obstacles_hit",
    "detection_accuracy_pct",
)
#: The pace levels with per-level measures.
PART_LEVELS = ("high", "low")


def part_metric_keys() -> list[str]:
    """Columns of the per-urgency measures (trials with a pace schedule)."""
    return [f"{k}_urgency_{u}" for u in PART_LEVELS for k in PART_METRIC_KEYS]


#: Keys of metrics.json that are text, not measures.
TEXT_KEYS = ("faults",)

#: Arbiter flags that mark a trial as faulted once shared control had been running.
FAULT_FLAGS = ("plan-stale", "plan-expired", "wheel-stale", "wheel-disengaged",
               "autonomy-safe-stop", "non-finite", "awaiting-resume", "wheel-lost",
               "torque-sensor-lost", "arbiter-restarted", "estop",
               "supervisor-lost")  # fmt: skip
#: workload-unknown counts once the estimate had been ok (its in-trial calibration at the start
#: of a trial is not a fault); the other flags of the log's system topics, see _system_faults


@dataclass(frozen=True)
class StageDefinition:
    threshold_m: float = AVOIDANCE_THRESHOLD_M
    window_before_m: float = AVOIDANCE_WINDOW_BEFORE_M
    window_after_m: float = AVOIDANCE_WINDOW_AFTER_M
    torque_tolerance_s: float = TORQUE_PAIR_TOLERANCE_S


@dataclass
class StageTrace:
    """The 100 Hz samples of one trial and their stage labels (used by metrics and plots)."""

    t_s: np.ndarray  # simulated time of each state sample
    s_m: np.ndarray
    lateral_error_m: np.ndarray
    tau_h_nm: np.ndarray  # paired human torque, NaN where no wheel state was near enough
    liftoff: np.ndarray  # bool
    in_trial: np.ndarray  # bool: inside the trial window
    avoidance: np.ndarray  # bool: obstacle-avoidance stage (subset of in_trial)
    excursions: list[tuple[int, int, bool]]  # (first, last) sample index, avoidance or not

    @property
    def lane_keeping(self) -> np.ndarray:
        return self.in_trial & ~self.avoidance


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) inclusive indices."""
    if mask.size == 0:
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def pair_nearest(t_query: np.ndarray, t_ref: np.ndarray, tolerance: float) -> np.ndarray:
    """Index into sorted ``t_ref`` of the nearest sample to each query, -1 when none is within
    ``tolerance``."""
    out = np.full(t_query.shape, -1, dtype=np.int64)
    if t_ref.size == 0 or t_query.size == 0:
        return out
    j = np.searchsorted(t_ref, t_query)
    lo = np.clip(j - 1, 0, t_ref.size - 1)
    hi = np.clip(j, 0, t_ref.size - 1)
    pick = np.where(np.abs(t_ref[hi] - t_query) < np.abs(t_ref[lo] - t_query), hi, lo)
    ok = np.abs(t_ref[pick] - t_query) <= tolerance
    out[ok] = pick[ok]
    return out


def build_trace(
    states: Sequence[schemas.VehicleState],
    wheels: Sequence[schemas.WheelState],
    obstacles_s: Iterable[float],
    t_start: float | None,
    t_end: float | None,
    track_length_m: float | None,
    stage: StageDefinition = StageDefinition(),
) -> StageTrace:
    obstacles = np.asarray(sorted(float(s) for s in obstacles_s), dtype=float)
    order = np.argsort([m.header.t_sim_s for m in states], kind="stable")
    st = [states[i] for i in order]
    t = np.array([m.header.t_sim_s for m in st], dtype=float)
    s = np.array([m.s_m for m in st], dtype=float)
    e = np.array([m.lateral_error_m for m in st], dtype=float)
    lift = np.array([m.liftoff for m in st], dtype=bool)

    wo = np.argsort([m.header.t_sim_s for m in wheels], kind="stable")
    tw = np.array([wheels[i].header.t_sim_s for i in wo], dtype=float)
    tauw = np.array([wheels[i].tau_h_nm for i in wo], dtype=float)
    idx = pair_nearest(t, tw, stage.torque_tolerance_s)
    tau = np.where(idx >= 0, tauw[np.clip(idx, 0, None)] if tauw.size else np.nan, np.nan)

    in_trial = np.ones(t.shape, dtype=bool)
    if t_start is not None:
        in_trial &= t >= t_start
    if t_end is not None:
        in_trial &= t <= t_end
    if track_length_m is not None and math.isfinite(track_length_m) and track_length_m > 0:
        in_trial &= s <= track_length_m

    avoid = np.zeros(t.shape, dtype=bool)
    excursions: list[tuple[int, int, bool]] = []
    for a, b in _runs((np.abs(e) >= stage.threshold_m) & in_trial):
        s_lo, s_hi = float(np.min(s[a : b + 1])), float(np.max(s[a : b + 1]))
        near = bool(
            obstacles.size
            and np.any(
                (s_lo <= obstacles + stage.window_after_m)
                & (s_hi >= obstacles - stage.window_before_m)
            )
        )
        excursions.append((a, b, near))
        if near:
            avoid[a : b + 1] = True
    return StageTrace(t, s, e, tau, lift, in_trial, avoid, excursions)


def _mean_abs(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.mean(np.abs(x))) if x.size else None


def _sample_dt(t: np.ndarray) -> np.ndarray:
    """Time each sample stands for: up to the next sample, capped at MAX_SAMPLE_DT_S."""
    if t.size == 0:
        return t
    d = np.diff(t)
    last = float(np.median(d)) if d.size else 0.0
    return np.clip(np.concatenate([d, [last]]), 0.0, MAX_SAMPLE_DT_S)


def compute_metrics_from_messages(
    messages: Iterable[tuple[str, schemas.Message, int]],
    obstacles_s: Iterable[float],
    track_length_m: float | None,
    stage: StageDefinition = StageDefinition(),
    pace_schedule: Sequence[str] = (),
) -> dict[str, Any]:
    """Metrics of spec section 6 from ``(key, message, log_time_ns)`` tuples (any order)."""
    metrics, _trace = metrics_and_trace(messages, obstacles_s, track_length_m, stage, pace_schedule)
    return metrics


def _part_levels(s_m: np.ndarray, schedule: Sequence[str], length_m: float) -> np.ndarray:
    """The pace level of each station: the schedule's parts are equal shares of the track (the
    surveillance task's rule, services/surveillance)."""
    n = len(schedule)
    k = np.clip((s_m / length_m * n).astype(int), 0, n - 1)
    return np.asarray(schedule, dtype=object)[k]


def part_metrics(
    trace: StageTrace,
    schedule: Sequence[str],
    length_m: float,
    obstacles_s: Sequence[float],
    hit_obstacles: Iterable[int],
    outcomes: Iterable[schemas.SurveillanceOutcome],
) -> dict[str, Any]:
    """The measures of PART_METRIC_KEYS over the parts of the track at each urgency level of the
    pace schedule: stage means over the level's samples, the time spent in its parts, the
    obstacles hit in them and the detection accuracy of its image sets."""
    out: dict[str, Any] = {}
    if not schedule or not length_m or trace.s_m.size == 0:
        return out
    level = _part_levels(trace.s_m, schedule, length_m)
    obst = np.asarray(obstacles_s, dtype=float)
    obst_level = _part_levels(obst, schedule, length_m) if obst.size else np.array([])
    hits = set(hit_obstacles)
    scored = list(outcomes)
    dt = _sample_dt(trace.t_s)
    for u in PART_LEVELS:
        if u not in schedule:
            continue
        m = level == u
        lk, av = trace.lane_keeping & m, trace.avoidance & m
        sets = [o for o in scored if o.urgency == u]
        right = sum(1 for o in sets if o.correct and not o.timed_out)
        out.update(
            {
                f"lane_keeping_error_m_urgency_{u}": _mean_abs(trace.lateral_error_m[lk]),
                f"lane_keeping_torque_nm_urgency_{u}": _mean_abs(trace.tau_h_nm[lk]),
                f"emergency_deviation_m_urgency_{u}": _mean_abs(trace.lateral_error_m[av]),
                f"obstacle_avoidance_torque_nm_urgency_{u}": _mean_abs(trace.tau_h_nm[av]),
                f"mission_duration_s_urgency_{u}": float(np.sum(dt[trace.in_trial & m])),
                f"obstacles_hit_urgency_{u}": sum(
                    1 for i in hits if i < obst_level.size and obst_level[i] == u
                ),
                f"detection_accuracy_pct_urgency_{u}": (
                    100.0 * right / len(sets) if sets else None
                ),
            }
        )
    return out


def metrics_and_trace(
    messages: Iterable[tuple[str, schemas.Message, int]],
    obstacles_s: Iterable[float],
    track_length_m: float | None,
    stage: StageDefinition = StageDefinition(),
    pace_schedule: Sequence[str] = (),
) -> tuple[dict[str, Any], StageTrace]:
    """Metrics and the labelled 100 Hz trace they were computed from (plots shade its stages);
    with a pace schedule, also the measures per urgency level (part_metrics)."""
    obstacles_s = [float(v) for v in obstacles_s]
    states: list[schemas.VehicleState] = []
    wheels: list[schemas.WheelState] = []
    events: list[schemas.VehicleEvent] = []
    outcomes: dict[int, schemas.SurveillanceOutcome] = {}
    faults: set[str] = set()
    engaged_once = False
    workload_seen = False
    system = _SystemFaults()
    for key, msg, _log_ns in messages:
        system.see(key, msg)
        if key == "arbiter/output" and isinstance(msg, schemas.ArbiterOutput):
            engaged_once = engaged_once or (msg.plan_ok and msg.wheel_ok)
            workload_seen = workload_seen or msg.workload_ok
            if engaged_once:
                faults.update(f for f in msg.flags if f in FAULT_FLAGS)
                if workload_seen and "workload-unknown" in msg.flags:
                    faults.add("workload-unknown")
        elif key == "autonomy/speed_limit" and isinstance(msg, schemas.SpeedLimit):
            if engaged_once and msg.fallback and workload_seen:
                faults.add("speed-limit-fallback")
        elif key == "wheel/state" and isinstance(msg, schemas.WheelState):
            if msg.engaged:
                engaged_once = True
            elif engaged_once and msg.watchdog_tripped:
                faults.add("wheel-watchdog")
        if key == "vehicle/state" and isinstance(msg, schemas.VehicleState):
            states.append(msg)
        elif key == "wheel/state" and isinstance(msg, schemas.WheelState):
            wheels.append(msg)
        elif key == "vehicle/event" and isinstance(msg, schemas.VehicleEvent):
            events.append(msg)
            if msg.kind == "diverged":
                faults.add("plant-diverged")
        elif key == "surveillance/outcome" and isinstance(msg, schemas.SurveillanceOutcome):
            outcomes[msg.set_id] = msg  # one outcome per image set; a re-score replaces it

    faults |= system.faults()
    events.sort(key=lambda ev: ev.header.t_sim_s)
    t_states = sorted(m.header.t_sim_s for m in states)
    started = [ev.header.t_sim_s for ev in events if ev.kind == "started"]
    t_start = started[0] if started else (t_states[0] if t_states else None)
    fin = [ev.header.t_sim_s for ev in events if ev.kind == "finished"]
    finished = bool(fin)
    t_finish = fin[0] if fin else None
    rollover = any(ev.kind == "rollover" for ev in events) or any(m.rollover for m in states)

    trace = build_trace(states, wheels, obstacles_s, t_start, t_finish, track_length_m, stage)
    lk, av = trace.lane_keeping, trace.avoidance
    lift_s = float(np.sum(_sample_dt(trace.t_s)[trace.in_trial & trace.liftoff]))

    hit_idx = {ev.obstacle_index for ev in events if ev.kind == "obstacle_hit"}
    hits_unindexed = sum(
        1 for ev in events if ev.kind == "obstacle_hit" and ev.obstacle_index is None
    )
    hit_idx.discard(None)

    if outcomes:
        right = sum(1 for o in outcomes.values() if o.correct and not o.timed_out)
        accuracy: float | None = 100.0 * right / len(outcomes)
    else:
        accuracy = None

    duration = None
    if finished and t_finish is not None and t_start is not None:
        duration = float(t_finish - t_start)

    metrics: dict[str, Any] = {
        "completed": bool(finished and not rollover),
        "lane_keeping_error_m": _mean_abs(trace.lateral_error_m[lk]),
        "lane_keeping_torque_nm": _mean_abs(trace.tau_h_nm[lk]),
        "emergency_deviation_m": _mean_abs(trace.lateral_error_m[av]),
        "obstacle_avoidance_torque_nm": _mean_abs(trace.tau_h_nm[av]),
        "mission_duration_s": duration,
        "obstacles_hit": len(hit_idx) + hits_unindexed,
        "liftoff_s": lift_s,
        "rollover": bool(rollover),
        "detection_accuracy_pct": accuracy,
        # faults seen once shared control was running (";"-joined, "" for a clean trial): the
        # trial is flagged for the experimenter
        "faults": ";".join(sorted(faults)),
    }
    if any(u in PART_LEVELS for u in pace_schedule) and track_length_m:
        metrics.update(
            part_metrics(
                trace, pace_schedule, track_length_m, sorted(obstacles_s),
                (i for i in hit_idx if i is not None), outcomes.values(),
            )
        )  # fmt: skip
    return metrics, trace


#: The topics the metrics are computed from.
METRIC_TOPICS = (
    "vehicle/state",
    "wheel/state",
    "vehicle/event",
    "surveillance/outcome",
    "arbiter/output",
    "autonomy/speed_limit",
    "system/processes",
    "system/status",
)


class _SystemFaults:
    """What the system topics of a real-time trial's log say went wrong once the trial ran:
    a process restarted or found hung (system/processes), sequence gaps or rejected messages in
    any service's inputs (system/status: counts that grew during the trial)."""

    def __init__(self) -> None:
        self.restarts: dict[str, tuple[int, int]] = {}  # first seen, last seen
        self.hangs: dict[str, tuple[int, int]] = {}
        self.gaps: dict[str, tuple[int, int]] = {}
        self.rejected: dict[str, tuple[int, int]] = {}

    @staticmethod
    def _track(d: dict[str, tuple[int, int]], name: str, n: int) -> None:
        first = d.get(name, (n, n))[0]
        d[name] = (first, n)

    def see(self, key: str, msg: schemas.Message) -> None:
        if key == "system/processes" and isinstance(msg, schemas.ProcessStates):
            for p in msg.processes:
                self._track(self.restarts, p.name, p.restarts)
                self._track(self.hangs, p.name, p.hangs)
        elif key == "system/status" and isinstance(msg, schemas.ServiceStatus):
            name = msg.process or msg.service
            self._track(self.gaps, name, sum(msg.seq_gaps.values()))
            self._track(self.rejected, name, sum(msg.rejected.values()))

    def faults(self) -> set[str]:
        out: set[str] = set()
        grew = [n for n, (a, b) in self.restarts.items() if b > a]
        out.update(f"process-restart:{n}" for n in grew)
        out.update(f"process-hung:{n}" for n, (a, b) in self.hangs.items() if b > a)
        if any(b > a for a, b in self.gaps.values()):
            out.add("seq-gaps")
        if any(b > a for a, b in self.rejected.values()):
            out.add("rejected-messages")
        return out


def log_geometry(path: str | os.PathLike[str]) -> tuple[list[float], float | None]:
    """Obstacle stations and track length from a log's ``trial`` metadata (docs/log_format.md)."""
    md = mcaplog.read_metadata(path)
    if "obstacles_s" not in md:
        raise ValueError(
            f"{path}: metadata 'trial' has no 'obstacles_s' (see docs/log_format.md); "
            "pass obstacles_s explicitly"
        )
    obstacles = [float(v) for v in json.loads(md["obstacles_s"])]
    raw = json.loads(md["track_length_m"]) if "track_length_m" in md else None
    return obstacles, (float(raw) if raw is not None else None)


def compute_metrics(
    path: str | os.PathLike[str],
    obstacles_s: Iterable[float] | None = None,
    track_length_m: float | None = None,
    stage: StageDefinition = StageDefinition(),
    records: Iterable[tuple[str, bytes, int]] | None = None,
) -> dict[str, Any]:
    """Metrics of one trial log; obstacle stations and track length from its metadata unless
    given. ``records``: the log's METRIC_TOPICS records as its writer kept them
    (``TrialLogWriter(keep=METRIC_TOPICS).kept``), decoded instead of read back from the file."""
    metrics, _ = compute_trace(path, obstacles_s, track_length_m, stage, records)
    return metrics


def compute_trace(
    path: str | os.PathLike[str],
    obstacles_s: Iterable[float] | None = None,
    track_length_m: float | None = None,
    stage: StageDefinition = StageDefinition(),
    records: Iterable[tuple[str, bytes, int]] | None = None,
) -> tuple[dict[str, Any], StageTrace]:
    """Metrics and the labelled 100 Hz trace of one trial log (``records``: compute_metrics)."""
    if obstacles_s is None:
        obstacles_s, md_length = log_geometry(path)
        if track_length_m is None:
            track_length_m = md_length
    messages = (
        mcaplog.read_log(path, topics=METRIC_TOPICS)
        if records is None
        else mcaplog.decode_records(r for r in records if r[0] in METRIC_TOPICS)
    )
    return metrics_and_trace(
        messages,
        obstacles_s,
        track_length_m,
        stage,
        log_pace_schedule(path),
    )


def log_pace_schedule(path: str | os.PathLike[str]) -> list[str]:
    """The trial's pace schedule from its log's ``config`` metadata ([] without one)."""
    md = mcaplog.read_metadata(path)
    if "config" not in md:
        return []
    return [str(u) for u in json.loads(md["config"]).get("pace_schedule", [])]


def write_metrics(metrics: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """Write metrics.json (strict JSON: a NaN would raise, never be written)."""
    Path(path).write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")


__all__ = [
    "AVOIDANCE_THRESHOLD_M",
    "AVOIDANCE_WINDOW_AFTER_M",
    "AVOIDANCE_WINDOW_BEFORE_M",
    "METRIC_KEYS",
    "PART_METRIC_KEYS",
    "StageDefinition",
    "StageTrace",
    "build_trace",
    "compute_metrics",
    "compute_metrics_from_messages",
    "compute_trace",
    "log_geometry",
    "metrics_and_trace",
    "pair_nearest",
    "part_metric_keys",
    "part_metrics",
    "write_metrics",
]
