"""The simulated participant as a pure core: it takes the driver's place on the bus.

It perceives only what a person in the station could: the driving display (sample-and-hold at the
display's refresh rate, seen only while the eyes are on it, after a perception delay), the wheel's
angle, rate and its own torque under its hands, and the surveillance screen (alerts, the set on
screen, its difficulty as shown; never the set's `truth`). It never reads the consolidation, beta,
w, the speed limit, the autonomy's plan or any condition label of the trial configuration; from
the configuration it takes only the physical world: the track (the road and the obstacles the
display shows), the display's refresh rate, and its own identity (participant seed, population).

Every 10 ms: the display and the eyes (perception.py), attention and the surveillance task
(attention.py), two-point steering through the arm (steering.py), experienced load
(experience.py); eye-tracker samples at 30 Hz from the eye model (eyes.py). After the trial,
`survey()` gives its NASA-TLX, workload and trust answers.
"""

from __future__ import annotations

import math

import numpy as np

from masc.runtime.config import load_params
from masc.runtime.core import Core, Inputs, Output
from schemas import (
    TOPICS,
    GazeSample,
    HumanTorque,
    SurveillanceResponse,
    SurveillanceScreen,
    SurveillanceSet,
    TrialConfig,
    VehicleState,
    WheelState,
    unstamped,
)
from schemas.survey import ParticipantReport
from world.station import ResumePress
from world.steering import SteeringParams
from world.track import Track, load_track
from world.vehicle import vehicle_footprint

from .attention import Attention
from .experience import Experience, LoadModel, answer_surveys
from .eyes import EyeModel
from .params import Individual, ParticipantParams, load_participant_params
from .perception import DisplayView, Frame
from .steering import Arm, TwoPointSteering

#: its eye tracker's rate: the gaze topic's (spec section 1: Tobii Pro Glasses 2 at 30 Hz)
EYE_RATE_HZ = TOPICS["eyes/gaze"].rate_hz

# Purpose tags of the per-trial random streams.
_MOTOR, _ATTENTION, _SURVEY, _EYES = 1, 2, 3, 4


def _stream(cfg: TrialConfig, tag: int) -> np.random.Generator:
    return np.random.default_rng([int(cfg.participant_seed), int(cfg.seed), tag, 0x5117])


class ParticipantCore(Core):
    name = "driver"
    period_s = TOPICS["driver/torque"].period_s  # the rate of its output (topic table)
    inputs = ("vehicle/state", "wheel/state", "surveillance/set", "surveillance/screen")
    outputs = ("driver/torque", "eyes/gaze", "surveillance/response", "participant/report")

    def __init__(
        self,
        cfg: TrialConfig,
        params: ParticipantParams | None = None,
        individual: Individual | None = None,
        track: Track | None = None,
    ) -> None:
        self.cfg = cfg
        self.resume = ResumePress()
        # its own car's half width, for noticing a hit on the display
        self.half_width_m = 0.5 * vehicle_footprint().width_m
        self.p = params or load_participant_params()
        self.ind = individual or Individual.draw(self.p, cfg.population, cfg.participant_seed)
        self.steer_geom = load_params("steering", SteeringParams)
        self.track = track or load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
        self.view = DisplayView(cfg.refresh_hz)
        self.steering = TwoPointSteering(self.p.driver, self.ind, self.track, self.steer_geom)
        self.arm = Arm(self.p.driver, self.ind, _stream(cfg, _MOTOR))
        self.attention = Attention(
            self.p.attention, self.p.surveillance, self.ind, _stream(cfg, _ATTENTION)
        )
        self.load_model = LoadModel(self.p.load)
        self.exp = Experience()
        # the same per half of the track (Experiment 2's per-half surveys), by the station the
        # display shows
        self.exp_halves = (Experience(), Experience())
        self._sets_counted = (0, 0)  # attention's seen / missed counts already given a half
        self._survey_rng = _stream(cfg, _SURVEY)
        eye_seed = int(
            np.random.SeedSequence([cfg.participant_seed, cfg.seed, _EYES]).generate_state(1)[0]
        )
        self.eyes = EyeModel(self.ind.eyes, eye_seed)
        self._next_eye_t = 0.0
        self._t_prev: float | None = None
        self._paddle_until = -1.0
        self._screens: dict[int, bool] = {}  # set_id -> a threat is drawn on the screen
        self._paddle: tuple[bool, bool] = (False, False)
        self._lateral_m = 0.0  # its own perceived lateral position relative to its path
        self._lateral_rate = 0.0  # and its rate (m/s, from the heading relative to the road)
        self._passed: set[int] = set()
        self.tau_h = 0.0

    # -- helpers ------------------------------------------------------------------------------

    def _perceive_lateral(self, f: Frame) -> None:
        """Lateral position and its rate, as the display shows them, relative to the path it
        means to drive: the centre line, or the lane it is changing to around an obstacle (off
        the centre line there is where it wants to be, not an error to correct before it may
        look away, nor a performance it would rate as poor)."""
        _, lat, psi_road = self.track.project(f.x_m, f.y_m, f.s_m)
        off = self.steering.path_offset
        slope = 0.5 * (off(f.s_m + 1.0, f.s_m) - off(f.s_m - 1.0, f.s_m))
        self._lateral_m = lat - off(f.s_m, f.s_m)
        self._lateral_rate = f.speed_mps * (math.sin(f.yaw_rad - psi_road) - slope)

    def time_to_tolerance_s(self, f: Frame, t_s: float) -> float:
        """Time to line crossing (TLC, Godthelp, Milgram & Blaauw 1984) of its own lateral
        tolerance (``defer_lateral_error_m``), from its last look at the display and the time
        since: lateral distance over lateral rate (the simple approximation, van Winsum et al.
        2000); infinite without lateral motion."""
        tol = self.p.attention.defer_lateral_error_m
        lat, v = self._lateral_m, self._lateral_rate
        if abs(lat) >= tol:
            return 0.0
        if abs(v) < 1e-6:
            return math.inf
        tlc = (tol - lat) / v if v > 0.0 else (tol + lat) / -v  # lat + v t reaches +-tol
        return max(0.0, tlc - max(0.0, t_s - f.t_s))

    def _notice_hits(self) -> None:
        """Barrel hits are obvious on the display (explosion), looked at or not."""
        f = self.view.frame
        if f is None:
            return
        for k, so in enumerate(self.track.obstacles_s):
            if k in self._passed or f.s_m < so:
                continue
            self._passed.add(k)
            # Lateral clearance of the first frame past it (a choppy display shows no closer one).
            _, lat, _ = self.track.project(f.x_m, f.y_m, f.s_m)
            if abs(lat) < self.track.obstacle_radius_m + self.half_width_m:
                self.exp.obstacles_hit += 1
                self._half_exp().obstacles_hit += 1

    def _half_exp(self) -> Experience:
        """The experience of the half of the track the display shows it in."""
        f = self.view.frame
        second = f is not None and f.s_m >= 0.5 * self.track.length_m
        return self.exp_halves[1 if second else 0]

    def _defer(self, f: Frame | None, t_s: float) -> bool:
        """Driving needs the eyes: a seen obstacle close ahead, a large lateral error, or too
        little time before the car leaves its lateral tolerance: a glance starts only when that
        time exceeds the glance plus a margin, and one under way ends when the margin is
        reached (the occlusion strategy of Godthelp, Milgram & Blaauw 1984)."""
        if f is None:
            return False
        a, d = self.p.attention, self.p.driver
        if abs(self._lateral_m) > a.defer_lateral_error_m:
            return True
        need = a.tlc_margin_s
        if self.attention.target == "driving":
            need += self.attention.max_glance_s(f.speed_mps)
        if self.time_to_tolerance_s(f, t_s) < need:
            return True
        u = max(f.speed_mps, 1.0)
        # where the car is now, from the last look at the display and the time since
        s_now = f.s_m + u * max(0.0, t_s - f.t_s)
        lead = d.avoid_ramp_in_m + a.defer_before_lane_change_s * u
        # until the share of the lane change that takes the car into the offset lane is done
        until = d.avoid_ramp_in_m * (1.0 - a.defer_lane_change_share)
        return any(until <= so - s_now <= lead for so in self.steering.seen_obstacles)

    # -- Core ---------------------------------------------------------------------------------

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        dt = self.period_s if self._t_prev is None else max(0.0, t_s - self._t_prev)
        self._t_prev = t_s
        veh = inp.fresh("vehicle/state", t_s)
        wheel = inp.fresh("wheel/state", t_s)
        sets = [m for m in inp.drain("surveillance/set") if isinstance(m, SurveillanceSet)]
        for m in inp.drain("surveillance/screen"):
            # what the screen shows (never the set's truth label): is a threat drawn, how big
            if isinstance(m, SurveillanceScreen):
                self._screens[m.set_id] = m.threat_area_px > 0.0 and m.threat_contrast > 0.0
                if len(self._screens) > 64:
                    self._screens.pop(next(iter(self._screens)))
        load = self.load_model.load
        out: list[Output] = []

        # The screen and the eyes.
        self.view.display(t_s, veh if isinstance(veh, VehicleState) else None)
        self._notice_hits()
        self.attention.on_screen(t_s, sets, load)
        on_road = self.attention.eyes_on_road(t_s)
        delay = self.ind.perception_delay_s + self.p.driver.perception_delay_load_s * load
        percept = self.view.look(t_s, on_road, delay)
        if percept is not None and self.view.percept_new:
            self._perceive_lateral(percept)
        speed = percept.speed_mps if percept is not None else 0.0

        # Attention and the surveillance task.
        presses = self.attention.step(
            t_s, dt, load, speed, self._defer(percept, t_s), screens=self._screens
        )
        for pr in presses:
            out.append(
                (
                    "surveillance/response",
                    SurveillanceResponse(
                        header=unstamped(), set_id=pr.set_id, answer=pr.answer, input="model"
                    ),
                )
            )  # type: ignore[arg-type]
            self._paddle = (pr.answer == "clear", pr.answer == "danger")
            self._paddle_until = t_s + self.p.surveillance.press_hold_s
        if t_s >= self._paddle_until:
            self._paddle = (False, False)

        # Steering through the arm.
        if isinstance(wheel, WheelState):
            theta, rate = wheel.angle_rad, wheel.rate_radps
        else:
            theta, rate = self.steering.theta_int, 0.0  # nothing felt: hold still
        watching = on_road and percept is not None
        theta_int = self.steering.update(
            dt, percept, self.view.percept_new, watching, theta, delay, self.view.frame_interval_s
        )
        arm = self.arm.command(dt, theta_int, theta, rate, load, self.steering.evasive, on_road)
        tau = self.arm.felt_nm
        self.tau_h = tau
        d = self.p.driver
        pedal = 1.0 if d.pedal_press_at_s <= t_s < d.pedal_press_at_s + d.pedal_hold_s else 0.0
        out.append(
            (
                "driver/torque",
                HumanTorque(
                    header=unstamped(valid=isinstance(wheel, WheelState)),
                    tau_h_nm=float(arm.active_nm),
                    hands_on=True,
                    arm_stiffness_nm_per_rad=float(arm.stiffness_nm_per_rad),
                    arm_damping_nm_s_per_rad=float(arm.damping_nm_s_per_rad),
                    arm_setpoint_rad=float(arm.setpoint_rad),
                    strength_nm=float(arm.strength_nm),
                    paddle_left=self._paddle[0],
                    paddle_right=self._paddle[1],
                    pedal=pedal,
                    # the wheel stopped assisting (a fault): it presses the resume button
                    resume=self.resume.step(t_s, isinstance(wheel, WheelState) and wheel.engaged),
                ),
            )
        )

        # Experienced load and the trial's experience (for the surveys).
        tp = self.attention.time_pressure
        self.load_model.update(
            dt, self._lateral_m, self.view.frame_interval_s, speed, tau, tp, not on_road
        )
        self.exp.add(dt, self.load_model.load, tp, tau, self.arm.spring_nm, self._lateral_m)
        half = self._half_exp()
        half.add(dt, self.load_model.load, tp, tau, self.arm.spring_nm, self._lateral_m)
        seen, missed = self.attention.sets_seen, self.attention.sets_missed
        half.sets_seen += seen - self._sets_counted[0]
        half.sets_missed += missed - self._sets_counted[1]
        self._sets_counted = (seen, missed)

        # Eye-tracker samples at 30 Hz.
        if t_s + 1e-9 >= self._next_eye_t:
            self._next_eye_t += 1.0 / EYE_RATE_HZ
            if self._next_eye_t <= t_s:
                self._next_eye_t = t_s + 1.0 / EYE_RATE_HZ
            g = self.eyes.sample(t_s, self.attention.target, self.load_model.load)
            out.append(("eyes/gaze", GazeSample.from_data(g, device="model")))
        return out

    def standby(self, t_s: float) -> list[Output]:
        """Waiting at the start: hands on the wheel, the pedal pressed after a moment."""
        pedal = 1.0 if t_s >= self.p.driver.pedal_delay_s else 0.0
        return [
            (
                "driver/torque",
                HumanTorque(header=unstamped(), tau_h_nm=0.0, hands_on=True, pedal=pedal),
            )
        ]

    def shutdown(self, t_s: float) -> list[Output]:
        """Hands off; and, once it has driven, what it would answer about the trial."""
        out: list[Output] = [
            ("driver/torque", HumanTorque(header=unstamped(), tau_h_nm=0.0, hands_on=False))
        ]
        if self._t_prev is not None:
            self.experience()
            # its own stream: the same values survey() gives, whoever asks first
            values = self._answers(_stream(self.cfg, _SURVEY))
            out.append(("participant/report", ParticipantReport(header=unstamped(), values=values)))
        return out

    # -- after the trial ----------------------------------------------------------------------

    def experience(self) -> dict[str, float]:
        """Mean experienced quantities of the trial (what the surveys are answered from)."""
        self.exp.sets_seen = self.attention.sets_seen
        self.exp.sets_missed = self.attention.sets_missed
        return self.exp.means()

    def remember(self) -> None:
        """Carry what it learnt in this trial (the answer window it expects) to the next one."""
        self.ind.experience["window_s"] = self.attention.window_s

    def survey(self) -> dict[str, float]:
        """NASA-TLX subscales (tlx_mental .. tlx_frustration, 0..100), tlx_raw (their mean),
        workload_scale (0..20) and trust_scale (1..7) for the trial just driven."""
        self.experience()
        self.remember()
        return self._answers(self._survey_rng)

    def _answers(self, rng: np.random.Generator) -> dict[str, float]:
        """The trial's answers, then each half's (keys ``h1.`` / ``h2.``: what it experienced in
        that half of the track, for surveys asked per half), from one stream in that order."""
        values = answer_surveys(self.exp, self.p.surveys, self.ind, rng)
        for h, exp in enumerate(self.exp_halves, start=1):
            for k, v in answer_surveys(exp, self.p.surveys, self.ind, rng).items():
                values[f"h{h}.{k}"] = v
        return values
