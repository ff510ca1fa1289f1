"""What the experimenter's dashboard shows of the bus: the pure core of the live hub.

`LiveView` takes decoded bus messages with their receive times and says what to send to the
pages: a trace sample at most every `TRACE_PERIOD_NS` (20 Hz: speed, speed limit, beta, w, e,
tau_h, tau_a, the vehicle's pose, the arbiter's flags), a health snapshot every
`HEALTH_PERIOD_NS` (1 Hz: every process from its liveliness token, the launcher's
`system/processes` and its own `system/status`; the eye tracker; the surveillance accuracy so
far; the alerts), and at once the events a person must not miss (an obstacle hit, the emergency
stop, a new attempt and its track). No bus, no clock, no I/O: the hub (hub.py) feeds it.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import Any

from schemas import (
    TOPICS,
    ArbiterOutput,
    EmergencyStop,
    Message,
    ProcessStates,
    RecorderReport,
    ServiceStatus,
    SpeedLimit,
    SurveillanceOutcome,
    TrialControl,
    VehicleEvent,
    VehicleState,
    WheelState,
    WorkloadEstimate,
)
from schemas.workload import EyeTrackerStatus

#: traces reach the pages at 20 Hz, health at 1 Hz (a browser needs no more; the bus runs 100 Hz)
TRACE_PERIOD_NS = 50_000_000
HEALTH_PERIOD_NS = 1_000_000_000
#: every topic the dashboard reads (subscribed once by the hub)
LIVE_TOPICS: tuple[str, ...] = (
    "vehicle/state",
    "vehicle/event",
    "arbiter/output",
    "autonomy/speed_limit",
    "wheel/state",
    "workload/estimate",
    "eyes/status",
    "surveillance/outcome",
    "system/status",
    "system/processes",
    "system/estop",
    "trial/control",
    "recorder/attempt",
)
#: the periodic topics of a trace sample (only their newest message matters)
TRACE_TOPICS = ("vehicle/state", "arbiter/output", "autonomy/speed_limit", "wheel/state",
                "workload/estimate")  # fmt: skip
#: a service whose `system/status` is older than this has stopped reporting
STATUS_STALE_S = 3.0
#: a trial is under way while vehicle states arrive within this
RUNNING_WITHIN_S = 1.0
#: the wheel's state older than this during a trial is stale (its own deadline is 50 ms: the
#: dashboard shows what lasts, the torque path reacts to the rest)
WHEEL_STALE_S = 0.5
#: an obstacle hit stays among the alerts this long
HIT_ALERT_S = 10.0
#: points of the path so far kept per attempt (20 Hz: over 15 minutes)
PATH_POINTS = 20_000
#: centre-line points sent for the map at most
MAP_POINTS = 2_000

#: what each arbiter flag means for the experimenter (flags not listed are shown as they are)
FLAG_TEXT: dict[str, tuple[str, str]] = {
    "awaiting-resume": ("critical", "torque path awaiting resume: the wheel's resume button or "
                                    "Resume (U)"),
    "wheel-stale": ("critical", "wheel state stale (arbiter)"),
    "wheel-disengaged": ("warning", "wheel motor disengaged"),
    "plan-stale": ("critical", "autonomy plan stale"),
    "plan-expired": ("critical", "autonomy plan expired"),
    "autonomy-safe-stop": ("critical", "autonomy gone: safe stop"),
    "workload-unknown": ("warning", "workload unknown: beta falls back"),
    "estop": ("critical", "emergency stop (arbiter)"),
}  # fmt: skip


def _f(v: float | None, nd: int = 4) -> float | None:
    """A finite float rounded for JSON (None stays None)."""
    if v is None or not math.isfinite(v):
        return None
    return round(float(v), nd)


@dataclass
class _Latest:
    msg: Message
    t_ns: int


@dataclass
class Survey:
    """Surveillance answers of one attempt."""

    n: int = 0
    correct: int = 0
    timed_out: int = 0

    def view(self) -> dict[str, Any]:
        pct = 100.0 * self.correct / self.n if self.n else None
        return {"n": self.n, "correct": self.correct, "timed_out": self.timed_out,
                "accuracy_pct": _f(pct, 1)}  # fmt: skip


@dataclass
class LiveView:
    """The dashboard's view of the bus (see the module's docstring)."""

    latest: dict[str, _Latest] = field(default_factory=dict)
    #: process-table name -> present (liveliness token)
    alive: dict[str, bool] = field(default_factory=dict)
    launcher: dict[str, dict[str, Any]] = field(default_factory=dict)
    launcher_t_ns: int = 0
    status: dict[str, _Latest] = field(default_factory=dict)
    estop_active: bool = False
    estop_reason: str = ""
    eyes: _Latest | None = None
    recorder_failed: str = ""
    trial_id: str = ""
    #: the attempt's configuration from its `trial/control` prepare (the map's track)
    track_spec: tuple[str, bool, int] | None = None
    survey: dict[str, Survey] = field(default_factory=dict)
    hits: collections.deque[tuple[int, dict[str, Any]]] = field(
        default_factory=lambda: collections.deque(maxlen=32)
    )
    path: list[tuple[float, float]] = field(default_factory=list)
    _sent_seq: dict[str, int] = field(default_factory=dict)
    _last_trace_ns: int = -(10**18)
    _trace_id: int = 0

    # -- input ----------------------------------------------------------------------------------

    def on_message(self, key: str, msg: Message, t_ns: int) -> list[dict[str, Any]]:
        """Take one message; returns what must reach the pages at once."""
        out: list[dict[str, Any]] = []
        if key in TRACE_TOPICS:
            self.latest[key] = _Latest(msg, t_ns)
            if key == "vehicle/state" and msg.header.trial_id != self.trial_id:
                out += self._new_trial(msg.header.trial_id, None)
        elif isinstance(msg, ServiceStatus):
            self.status[msg.process or msg.service] = _Latest(msg, t_ns)
        elif isinstance(msg, ProcessStates):
            self.launcher = {p.name: p.model_dump(mode="json") for p in msg.processes}
            self.launcher_t_ns = t_ns
        elif isinstance(msg, EmergencyStop):
            if msg.active != self.estop_active:
                out.append({"type": "estop", "active": msg.active, "reason": msg.reason})
            self.estop_active, self.estop_reason = msg.active, msg.reason
        elif isinstance(msg, EyeTrackerStatus):
            self.eyes = _Latest(msg, t_ns)
        elif isinstance(msg, SurveillanceOutcome):
            sv = self.survey.setdefault(msg.header.trial_id, Survey())
            sv.n += 1
            sv.correct += int(msg.correct)
            sv.timed_out += int(msg.timed_out)
            out.append({"type": "surveillance", "trial": msg.header.trial_id, **sv.view()})
        elif isinstance(msg, VehicleEvent):
            ev = {"type": "event", "trial": msg.header.trial_id, "kind": msg.kind,
                  "s_m": _f(msg.s_m, 1), "x_m": _f(msg.x_m, 2), "y_m": _f(msg.y_m, 2),
                  "obstacle_index": msg.obstacle_index, "detail": msg.detail}  # fmt: skip
            if msg.kind == "obstacle_hit":
                self.hits.append((t_ns, ev))
            out.append(ev)
        elif isinstance(msg, TrialControl):
            if msg.command == "prepare" and msg.config is not None:
                c = msg.config
                spec = (str(c.track), bool(c.obstacles), int(c.obstacle_count))
                if msg.header.trial_id != self.trial_id or spec != self.track_spec:
                    out += self._new_trial(msg.header.trial_id, spec)
        elif isinstance(msg, RecorderReport):
            self.recorder_failed = msg.error or "failed" if msg.state == "failed" else ""
        return out

    def _new_trial(self, trial_id: str, spec: tuple[str, bool, int] | None) -> list[dict[str, Any]]:
        if trial_id != self.trial_id:
            self.path = []
            self.hits.clear()
            self.recorder_failed = ""
        self.trial_id = trial_id
        if spec is not None:
            self.track_spec = spec
        return [{"type": "trial", "trial": trial_id, "track": self.track_spec}]

    def set_alive(self, process: str, present: bool) -> None:
        self.alive[process] = present

    # -- output ---------------------------------------------------------------------------------

    @property
    def next_trace_ns(self) -> int:
        """When the next trace sample may go out."""
        return self._last_trace_ns + TRACE_PERIOD_NS

    def snapshot_path(self) -> list[tuple[float, float]]:
        return list(self.path)

    def trace(self, now_ns: int) -> dict[str, Any] | None:
        """A trace sample when one is due (20 Hz at most) and the vehicle or the arbiter said
        something new since the last one; else None. It names the sequence number and source of
        every message it took values from (the tests compare them with the bus)."""
        if now_ns - self._last_trace_ns < TRACE_PERIOD_NS:
            return None
        fresh = [
            k for k in ("vehicle/state", "arbiter/output")
            if k in self.latest and self.latest[k].msg.header.seq != self._sent_seq.get(k)
        ]  # fmt: skip
        if not fresh:
            return None
        self._last_trace_ns = now_ns
        self._trace_id += 1
        src: dict[str, dict[str, Any]] = {}
        for k, lt in self.latest.items():
            h = lt.msg.header
            self._sent_seq[k] = h.seq
            src[k] = {"seq": h.seq, "source": h.source, "trial": h.trial_id,
                      "t_pub_ns": h.t_mono_ns, "t_recv_ns": lt.t_ns}  # fmt: skip
        out: dict[str, Any] = {"type": "trace", "id": self._trace_id, "trial": self.trial_id,
                               "src": src}  # fmt: skip
        vs = self._msg("vehicle/state", VehicleState)
        if vs is not None:
            out.update(t_s=_f(vs.header.t_sim_s, 3), x_m=_f(vs.x_m, 3), y_m=_f(vs.y_m, 3),
                       yaw_rad=_f(vs.yaw_rad), s_m=_f(vs.s_m, 2), speed_mps=_f(vs.u_mps, 3),
                       lateral_error_m=_f(vs.lateral_error_m, 3))  # fmt: skip
            if vs.header.trial_id == self.trial_id and len(self.path) < PATH_POINTS:
                self.path.append((round(vs.x_m, 3), round(vs.y_m, 3)))
        ao = self._msg("arbiter/output", ArbiterOutput)
        if ao is not None:
            out.update(beta=_f(ao.beta), w=_f(ao.w), e=_f(ao.e), tau_h_nm=_f(ao.tau_h_nm),
                       tau_a_nm=_f(ao.tau_a_nm), flags=list(ao.flags))  # fmt: skip
        sl = self._msg("autonomy/speed_limit", SpeedLimit)
        if sl is not None:
            out.update(speed_limit_mps=_f(sl.speed_max_mps, 3), speed_mode=sl.mode)
        ws = self._msg("wheel/state", WheelState)
        if ws is not None:
            out.update(wheel_angle_rad=_f(ws.angle_rad), engaged=ws.engaged, pedal=_f(ws.pedal, 2))
        # the time the newest value was published: what the latency is measured from
        newest = max((v for v in src.values()), key=lambda d: d["t_recv_ns"])
        out["t_pub_ns"] = newest["t_pub_ns"]
        out["t_recv_ns"] = newest["t_recv_ns"]
        return out

    def _msg(self, key: str, cls: type[Any]) -> Any:
        lt = self.latest.get(key)
        return lt.msg if lt is not None and isinstance(lt.msg, cls) else None

    def _age_s(self, key: str, now_ns: int) -> float | None:
        lt = self.latest.get(key)
        return None if lt is None else (now_ns - lt.t_ns) / 1e9

    def running(self, now_ns: int) -> bool:
        age = self._age_s("vehicle/state", now_ns)
        return age is not None and age < RUNNING_WITHIN_S

    def processes(self, now_ns: int) -> list[dict[str, Any]]:
        """Every process known from liveliness, the launcher or its own status report."""
        names = sorted(set(self.alive) | set(self.launcher) | set(self.status))
        out = []
        for n in names:
            st = self.status.get(n)
            s: ServiceStatus | None = st.msg if st is not None else None  # type: ignore[assignment]
            age = (now_ns - st.t_ns) / 1e9 if st is not None else None
            la = self.launcher.get(n, {})
            stale = []
            if s is not None and s.state == "running" and age is not None and age < STATUS_STALE_S:
                # an aperiodic input (events, the stop) is quiet when nothing happens: not stale
                periodic = {k for k in s.inputs if k not in TOPICS or TOPICS[k].rate_hz > 0}
                stale = sorted(k for k, i in s.inputs.items() if not i.alive and k in periodic)
            out.append({
                "name": n,
                "alive": self.alive.get(n),
                "launcher": la.get("state"),
                "restarts": la.get("restarts"),
                "state": s.state if s is not None else None,
                "status_age_s": _f(age, 1),
                "status_stale": age is not None and age >= STATUS_STALE_S,
                "stale_inputs": stale,
                "lag_p99_ms": _f(s.lag_p99_ms, 2) if s is not None else None,
                "trial": s.header.trial_id if s is not None else "",
            })  # fmt: skip
        return out

    def alerts(self, now_ns: int, bus: str, estop_service: bool) -> list[dict[str, Any]]:
        """What is wrong now, most serious first (each with a stable id for the page)."""
        out: list[dict[str, Any]] = []

        def add(aid: str, level: str, text: str) -> None:
            out.append({"id": aid, "level": level, "text": text})

        if self.estop_active or estop_service:
            add("estop", "critical", "EMERGENCY STOP active" + (
                f": {self.estop_reason}" if self.estop_reason else ""))  # fmt: skip
        if bus == "unreachable":
            add("bus", "critical", "bus unreachable: no live data, trials cannot run")
        for t, ev in self.hits:
            if (now_ns - t) / 1e9 < HIT_ALERT_S:
                where = f" at {ev['s_m']:.0f} m" if ev.get("s_m") is not None else ""
                idx = ev.get("obstacle_index")
                add(
                    f"hit-{t}",
                    "critical",
                    f"obstacle hit{f' (obstacle {idx + 1})' if idx is not None else ''}{where}",
                )
        running = self.running(now_ns)
        ao = self._msg("arbiter/output", ArbiterOutput)
        ao_age = self._age_s("arbiter/output", now_ns)
        if ao is not None and ao_age is not None and ao_age < RUNNING_WITHIN_S:
            for fl in ao.flags:
                level, text = FLAG_TEXT.get(fl, ("warning", fl))
                add(f"flag-{fl}", level, text)
        w_age = self._age_s("wheel/state", now_ns)
        if running and (w_age is None or w_age > WHEEL_STALE_S):
            add("wheel-stale", "critical", "wheel state stale: no wheel readings" + (
                f" for {w_age:.1f} s" if w_age is not None else ""))  # fmt: skip
        for p in self.processes(now_ns):
            n = p["name"]
            if p["launcher"] == "crashed":
                add(f"proc-{n}", "critical", f"{n} crashed")
            elif p["launcher"] == "restarting":
                add(f"proc-{n}", "warning", f"{n} restarting")
            elif p["alive"] is False:
                add(f"proc-{n}", "critical", f"{n} gone (no liveliness)")
            elif p["stale_inputs"]:
                add(f"proc-{n}", "warning", f"{n}: stale {', '.join(p['stale_inputs'])}")
        if self.recorder_failed:
            add("recorder", "critical", f"recorder failed: {self.recorder_failed}")
        eyes = self.eyes_view(now_ns)
        if eyes is not None and eyes["link"] in ("disconnected", "closed"):
            add("eyes", "warning", f"eye tracker {eyes['link']}")
        wl = self._msg("workload/estimate", WorkloadEstimate)
        if running and wl is not None and wl.state in ("degraded", "no-eye-data"):
            add("workload", "warning", f"workload estimate {wl.state}")
        order = {"critical": 0, "warning": 1}
        out.sort(key=lambda a: order.get(a["level"], 2))
        return out

    def eyes_view(self, now_ns: int) -> dict[str, Any] | None:
        """The eye tracker: its link (eyes/status) and what the estimator makes of its data
        (workload/estimate: calibrating, ok, degraded, no-eye-data)."""
        wl = self._msg("workload/estimate", WorkloadEstimate)
        if self.eyes is None and wl is None:
            return None
        es: EyeTrackerStatus | None = self.eyes.msg if self.eyes is not None else None  # type: ignore[assignment]
        return {
            "device": es.device if es is not None else "",
            "link": es.state if es is not None else None,
            "detail": es.detail if es is not None else "",
            "samples": es.samples if es is not None else None,
            "estimator": wl.state if wl is not None else None,
            "source": wl.source if wl is not None else None,
            "estimate_age_s": _f(self._age_s("workload/estimate", now_ns), 1),
        }

    def health(self, now_ns: int, bus: str, estop_service: bool) -> dict[str, Any]:
        sv = self.survey.get(self.trial_id)
        return {
            "type": "health",
            "bus": bus,
            "estop": {"active": self.estop_active or estop_service, "reason": self.estop_reason},
            "trial": self.trial_id,
            "running": self.running(now_ns),
            "processes": self.processes(now_ns),
            "eyes": self.eyes_view(now_ns),
            "surveillance": (sv or Survey()).view(),
            "alerts": self.alerts(now_ns, bus, estop_service),
        }
