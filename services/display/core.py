"""The driver display's logic, without I/O: which vehicle states become frames (the refresh
model), what a frame carries (pose, obstacle hits, trial flags), the steering torque from the
pages' keys and gamepads, the surveillance answers of the combined page, and the display's
status from what the pages measure.

The shells (live.py on the bus, replay.py from a log) feed it states and events and give it
time: the monotonic clock in ns for measurements, the trial time of the messages for the
picture. Nothing here reads a clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from schemas import (
    DisplayStatus,
    HumanTorque,
    SurveillanceResponse,
    SurveillanceSet,
    TrialConfig,
    VehicleEvent,
    VehicleState,
    unstamped,
)
from schemas.display import SteeringSource, Theme
from schemas.trial import task_urgency
from world.track import Track

from .frames import FrameScheduler
from .params import DisplayParams
from .scene import build_scene
from .steering import SteeringInput

Mode = Literal["live", "replay"]
Role = Literal["driver", "observer"]


@dataclass
class FrameRecord:
    """One frame sent to the pages and what the driver page reported of it (monotonic ns)."""

    n: int
    state_seq: int
    t_sim_s: float
    t_origin_ns: int  # the state's arrival at this process (live) or its emission (replay)
    drawn_ns: int | None = None
    presented_ns: int | None = None


@dataclass
class PageReport:
    renderer: str = ""
    theme: Theme = "road"
    achieved_hz: float = 0.0
    frames_drawn: int = 0
    frames_presented: int = 0
    visible: bool = False
    animation_hz: float = 0.0


def steering_allowed(cfg: TrialConfig, p: DisplayParams) -> bool:
    """The display steers only when a person drives a real-time trial (no simulated driver
    publishes driver/torque then); lockstep and replays have no person at the wheel."""
    return p.steering.enabled and cfg.driver == "human" and cfg.mode == "realtime"


def percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


class DisplayCore:
    def __init__(
        self,
        cfg: TrialConfig,
        params: DisplayParams,
        track: Track,
        *,
        mode: Mode = "live",
        steering: bool = False,
        theme: Theme | None = None,
        surveillance_url: str = "",
        surveillance_keys: dict[str, list[str]] | None = None,
    ) -> None:
        self.cfg = cfg
        self.p = params
        self.track = track
        self.mode: Mode = mode
        self.theme: Theme = theme or params.theme
        self.steering_on = steering
        self.surveillance_url = surveillance_url
        self.surveillance_keys = surveillance_keys or {"danger": [], "clear": []}
        self.scheduler = FrameScheduler(cfg.refresh_hz)
        self.steer = SteeringInput(params.steering)
        self.scene = build_scene(track, params.scene)
        self.hits: list[dict[str, Any]] = []
        self.last_state: VehicleState | None = None
        self.frames: deque[FrameRecord] = deque(maxlen=params.status.latency_frames)
        self._by_n: dict[int, FrameRecord] = {}
        self.page = PageReport()
        self.surveillance_set: SurveillanceSet | None = None
        self.steering_source: SteeringSource = "off" if not steering else "idle"
        self.task_runs = task_urgency(cfg.urgency, cfg.pace_schedule) != "none"
        self.rejected = 0  # page messages refused
        self.frames_sent = 0
        self._shown: VehicleState | None = None  # the state of the last frame

    def new_trial(self, cfg: TrialConfig, track: Track, steering: bool) -> None:
        """Start over for the next attempt of a session (the long-lived display): its track,
        refresh rate and steering, no frames or hits yet."""
        fresh = DisplayCore(
            cfg,
            self.p,
            track,
            mode=self.mode,
            steering=steering,
            theme=self.theme,
            surveillance_url=self.surveillance_url,
            surveillance_keys=self.surveillance_keys,
        )
        self.__dict__.update(fresh.__dict__)

    # -- what pages get ------------------------------------------------------------------------

    def hello(self, role: Role, theme: Theme | None = None) -> dict[str, Any]:
        p = self.p
        return {
            "type": "hello",
            "mode": self.mode,
            "role": role,
            "trial_id": self.cfg.trial_id,
            "refresh_hz": self.cfg.refresh_hz,
            "theme": theme or self.theme,
            "camera": p.camera.model_dump(),
            "bonnet": p.bonnet.model_dump(),
            "alert": p.alert.model_dump(),
            "steering": {
                "enabled": self.steering_on and role == "driver",
                "left_keys": p.steering.left_keys,
                "right_keys": p.steering.right_keys,
                "gamepad_axis": p.steering.gamepad_axis,
                "heartbeat_s": p.steering.heartbeat_s,
            },
            # the combined page embeds the surveillance page only when the task runs
            "surveillance": {
                "url": self.surveillance_url if self.task_runs else "",
                **self.surveillance_keys,
            },
            "status": {"period_s": p.status.period_s, "rate_window_s": p.status.rate_window_s},
            "photodiode": p.photodiode.model_dump(),
            "scene": self.scene,
            # the picture on screen now, for a page that joins between frames
            "frame": self._payload(self._shown, self.frames_sent) if self._shown else None,
        }

    def _payload(self, st: VehicleState, n: int) -> dict[str, Any]:
        t = st.header.t_sim_s
        # hits up to this frame's time (a replay seeks back and forth); live events of the same
        # tick may arrive a little after the state: they show with the next frame
        hits = [h for h in self.hits if h["t"] <= t + 1e-6]
        return {
            "type": "frame",
            "n": n,
            "seq": st.header.seq,
            "t": t,
            "x": st.x_m,
            "y": st.y_m,
            "yaw": st.yaw_rad,
            "pitch": st.pitch_rad,
            "roll": st.roll_rad,
            "u": st.u_mps,
            "s": st.s_m,
            "lat": st.lateral_error_m,
            "hits": hits,
            "finished": st.finished,
            "rollover": st.rollover,
            "on_road": st.on_road,
        }

    # -- the state stream ----------------------------------------------------------------------

    def on_state(self, st: VehicleState, t_origin_ns: int) -> dict[str, Any] | None:
        """A vehicle state: the frame to send when it is shown, else None (held picture)."""
        self.last_state = st
        if not self.scheduler.offer(st.header.t_sim_s):
            return None
        return self._frame(st, t_origin_ns)

    def show_now(self, st: VehicleState, t_origin_ns: int) -> dict[str, Any]:
        """Show this state at once (a replay's seek) and keep the refresh grid after it."""
        self.last_state = st
        self.scheduler.seek(st.header.t_sim_s)
        return self._frame(st, t_origin_ns)

    def _frame(self, st: VehicleState, t_origin_ns: int) -> dict[str, Any]:
        self.frames_sent += 1
        self._shown = st
        rec = FrameRecord(self.frames_sent, st.header.seq, st.header.t_sim_s, t_origin_ns)
        if len(self.frames) == self.frames.maxlen:
            self._by_n.pop(self.frames[0].n, None)
        self.frames.append(rec)
        self._by_n[rec.n] = rec
        return self._payload(st, rec.n)

    def on_event(self, ev: VehicleEvent) -> None:
        if ev.kind != "obstacle_hit" or ev.obstacle_index is None:
            return
        if all(h["index"] != ev.obstacle_index for h in self.hits):
            self.hits.append(
                {"index": ev.obstacle_index, "t": ev.header.t_sim_s, "x": ev.x_m, "y": ev.y_m}
            )

    def set_events(self, events: list[VehicleEvent]) -> None:
        """The events of a replayed log (their times decide what each frame shows)."""
        self.hits = []
        for ev in events:
            self.on_event(ev)

    # -- steering ------------------------------------------------------------------------------

    def on_input(self, t_s: float, left: bool, right: bool, axis: float | None) -> None:
        if self.steering_on:
            self.steer.update(t_s, left, right, axis)

    def release_input(self) -> None:
        self.steer.release()

    def torque(self, t_s: float) -> HumanTorque | None:
        """The hands on the simulated wheel at t_s (monotonic s), or None when the display
        does not steer this trial."""
        if not self.steering_on:
            return None
        out = self.steer.step(t_s)
        self.steering_source = out.source
        tau = out.torque_nm if math.isfinite(out.torque_nm) else 0.0
        return HumanTorque(header=unstamped(), tau_h_nm=float(tau), hands_on=out.hands_on)

    # -- the surveillance task on the combined page --------------------------------------------

    def on_surveillance_set(self, msg: SurveillanceSet) -> None:
        self.surveillance_set = msg

    def answer(self, answer: Literal["danger", "clear"]) -> SurveillanceResponse | None:
        """A key of the surveillance task pressed on the combined page: the answer to the set on
        screen (the task's core counts the first one within the pace)."""
        s = self.surveillance_set
        if s is None or s.phase != "set":
            return None
        return SurveillanceResponse(
            header=unstamped(), set_id=s.set_id, answer=answer, input="keyboard"
        )

    # -- what the pages measure ----------------------------------------------------------------

    def on_ready(self, renderer: str, theme: Theme) -> None:
        self.page.renderer = renderer
        self.page.theme = theme

    def on_drawn(self, now_ns: int, n: int, since_draw_ms: float, since_present_ms: float) -> None:
        rec = self._by_n.get(n)
        if rec is None:
            return
        rec.drawn_ns = now_ns - round(since_draw_ms * 1e6)
        rec.presented_ns = now_ns - round(since_present_ms * 1e6)

    def on_page_status(
        self,
        achieved_hz: float,
        frames_drawn: int,
        frames_presented: int,
        visible: bool,
        animation_hz: float,
    ) -> None:
        pg = self.page
        pg.achieved_hz, pg.frames_drawn, pg.frames_presented = (
            achieved_hz,
            frames_drawn,
            frames_presented,
        )
        pg.visible, pg.animation_hz = visible, animation_hz

    def page_gone(self) -> None:
        """The driver page disconnected: its figures no longer describe the screen."""
        self.page = PageReport()
        self.release_input()

    def latencies_ms(self, which: Literal["drawn", "presented"] = "drawn") -> list[float]:
        out = []
        for r in self.frames:
            t = r.drawn_ns if which == "drawn" else r.presented_ns
            if t is not None:
                out.append((t - r.t_origin_ns) / 1e6)
        return out

    def status(self, clients: int) -> DisplayStatus:
        lat = self.latencies_ms()
        p50, p95 = percentile(lat, 50), percentile(lat, 95)
        pg = self.page
        return DisplayStatus(
            header=unstamped(valid=bool(pg.renderer) and pg.visible),
            theme=self.theme,
            refresh_hz=self.cfg.refresh_hz,
            clients=clients,
            frames_sent=self.frames_sent,
            frames_drawn=pg.frames_drawn,
            frames_presented=pg.frames_presented,
            achieved_hz=round(pg.achieved_hz, 4),
            page_visible=pg.visible,
            renderer=pg.renderer[:256],
            latency_p50_ms=None if p50 is None else max(0.0, round(p50, 3)),
            latency_p95_ms=None if p95 is None else max(0.0, round(p95, 3)),
            steering=self.steering_source if self.steering_on else "off",
        )

    def frame_log(self) -> list[dict[str, Any]]:
        """The last frames with their page reports (GET /stats: tests and the benchmark)."""
        return [
            {
                "n": r.n,
                "seq": r.state_seq,
                "t_sim_s": r.t_sim_s,
                "origin_ns": r.t_origin_ns,
                "drawn_ns": r.drawn_ns,
                "presented_ns": r.presented_ns,
            }
            for r in self.frames
        ]
