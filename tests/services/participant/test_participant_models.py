"""Qualitative behaviour of the simulated participant's sub-models, with hand-built inputs
(masc/lab/participant_harness.py: the model on the simulated wheel and a single-track vehicle)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from masc.lab.participant_harness import run_loop
from masc.runtime.core import Inputs
from schemas import SurveillanceSet, TrialConfig, VehicleState, unstamped
from services.participant.attention import Attention, Observer
from services.participant.core import ParticipantCore
from services.participant.experience import Experience, answer_surveys
from services.participant.params import Individual, load_participant_params
from services.participant.perception import DisplayView

P = load_participant_params()


def _cfg(**kw: object) -> TrialConfig:
    base = {"trial_id": "t", "driver": "model", "obstacles": False}
    base.update(kw)
    return TrialConfig(**base)  # type: ignore[arg-type]


def _sets(pace: float, duration: float, difficulty: float = 0.5, truth: str | None = None):
    """A set every pace + 0.5 s (the set until its deadline, then the white transition)."""
    out, t, k = [], 1.0, 0
    while t < duration:
        kw = dict(
            set_id=k,
            onset_s=t,
            deadline_s=t + pace,
            pace_s=pace,
            stimulus_seed=k,
            difficulty=difficulty,
            truth=truth,
        )
        out.append((t, SurveillanceSet(header=unstamped(), phase="set", **kw)))
        out.append((t + pace, SurveillanceSet(header=unstamped(), phase="transition", **kw)))
        t += pace + 0.5
        k += 1
    return out


def _mean_abs(x: np.ndarray) -> float:
    return float(np.mean(np.abs(x)))


def test_torque_grows_with_disagreement() -> None:
    """An autonomy that holds the wheel at an angle the participant does not want: the further
    off, the more torque the participant applies against it."""
    taus = []
    for offset in (0.0, 0.15, 0.3):

        def spring(t: float, th: float, om: float, lat: float, off: float = offset) -> float:
            return 1.8 * (off - th) - 0.05 * om  # autonomy PID stiffness at the hand wheel

        r = run_loop(_cfg(), 30.0, 12.5, autonomy=spring)
        taus.append(_mean_abs(r.tau_h_nm[r.t_s > 10]))
    assert taus[0] < taus[1] < taus[2]
    assert taus[2] > 2 * taus[0]


def test_yields_to_an_agreeing_autonomy() -> None:
    """An autonomy that turns the wheel the way the participant steers by itself (its own solo
    wheel angle as the reference) leaves it little to push; the same autonomy offset by 0.15 rad
    is fought with several times the torque."""
    solo = run_loop(_cfg(), 30.0, 12.5)

    def autonomy(offset_rad: float):
        def pd(t: float, th: float, om: float, lat: float) -> float:
            ref = float(np.interp(t, solo.t_s, solo.wheel_angle_rad)) + offset_rad
            return 1.8 * (ref - th) - 0.05 * om

        return pd

    agree = run_loop(_cfg(), 30.0, 12.5, autonomy=autonomy(0.0))
    fight = run_loop(_cfg(), 30.0, 12.5, autonomy=autonomy(0.15))
    late = agree.t_s > 10
    assert 3.0 * _mean_abs(agree.tau_h_nm[late]) < _mean_abs(fight.tau_h_nm[late])


def test_slow_display_refresh_raises_tracking_error() -> None:
    err = {}
    for hz in (20.0, 2.5):
        e = [
            _mean_abs(
                run_loop(_cfg(refresh_hz=hz, participant_seed=s), 40.0, 12.5).lateral_error_m[400:]
            )
            for s in range(4)
        ]
        err[hz] = float(np.mean(e))
    # the calibrated arm (30 Nm/rad) holds the wheel between frames: the effect differs between
    # participants (x1.0-2.3 on these four), 1.26 on their mean; 1.5 with the 17 Nm/rad arm
    assert err[2.5] > 1.15 * err[20.0]


def test_faster_pace_less_road_glance_time_and_larger_pupils() -> None:
    res = {pace: run_loop(_cfg(), 60.0, 12.5, sets=_sets(pace, 60.0)) for pace in (1.5, 6.5)}
    assert res[1.5].road_share() < res[6.5].road_share() < 1.0
    pupil = {p: float(np.nanmean(r.pupil_mm[len(r.pupil_mm) // 4 :])) for p, r in res.items()}
    assert pupil[1.5] > pupil[6.5]
    # gaze samples fall on both screens
    assert {"driving", "surveillance"} <= set(res[1.5].gaze_aoi)


def test_no_new_road_information_while_looking_away() -> None:
    view = DisplayView(20.0)
    seen = []
    for k in range(100):
        t = k * 0.01
        vs = VehicleState.neutral(x_m=t * 10, u_mps=10.0, s_m=t * 10)
        view.display(t, vs)
        f = view.look(t, eyes_on_road=k < 50, delay_s=0.2)
        seen.append(None if f is None else f.t_s)
    # sample-and-hold at 20 Hz, 0.2 s late; frozen at the last frame seen before t = 0.5 s
    assert seen[30] == pytest.approx(0.10)
    assert seen[99] == pytest.approx(0.45)
    assert len({s for s in seen if s is not None}) == 10  # frames 0.00 .. 0.45


def test_responses_slow_under_load() -> None:
    ind = Individual.draw(P, "default", 3)
    obs = Observer(P.surveillance, ind)
    assert obs.mean_inspect_s(0.5, 0.9) > obs.mean_inspect_s(0.5, 0.1)
    rts = {}
    for load in (0.1, 0.9):
        times = []
        for seed in range(20):
            att = Attention(P.attention, P.surveillance, ind, np.random.default_rng(seed))
            msg = SurveillanceSet(
                header=unstamped(),
                set_id=0,
                phase="set",
                onset_s=0.0,
                deadline_s=6.5,
                pace_s=6.5,
                stimulus_seed=0,
                difficulty=0.5,
            )
            att.on_screen(1.0, [msg], load)
            for k in range(101, 900):
                if att.step(k * 0.01, 0.01, load, 12.5, defer=False):
                    times.append(k * 0.01 - 1.0)
                    break
        rts[load] = float(np.mean(times))
    assert rts[0.9] > rts[0.1]


def test_observer_accuracy_needs_inspection_and_easier_stimuli() -> None:
    ind = Individual.draw(P, "default", 0)
    obs = Observer(P.surveillance, ind)
    assert obs.dprime(0.0, 1.0) > obs.dprime(1.0, 1.0) > 0
    assert obs.dprime(0.5, 2.0) > obs.dprime(0.5, 0.4) > obs.dprime(0.5, 0.1) == 0.0
    rng = np.random.default_rng(0)

    def acc(d: float, t: float) -> float:
        return np.mean(
            [obs.decide(s, d, t, rng) == ("danger" if s else "clear") for s in [True, False] * 300]
        )

    assert acc(0.0, 2.0) > 0.85 > acc(1.0, 0.25)


def test_answers_never_depend_on_the_truth_field() -> None:
    """The set's `truth` is for scoring only: the participant behaves identically either way."""
    runs = [
        run_loop(_cfg(), 20.0, 12.5, sets=_sets(1.5, 20.0, truth=tr)) for tr in ("danger", "clear")
    ]
    assert runs[0].responses == runs[1].responses
    np.testing.assert_array_equal(runs[0].tau_h_nm, runs[1].tau_h_nm)


def test_tlx_rises_with_demand() -> None:
    ind = Individual.draw(P, "default", 1)
    low, high = Experience(), Experience()
    for _ in range(1000):
        low.add(0.01, 0.2, 0.1, 0.1, 0.1, 0.1)
        high.add(0.01, 0.9, 0.8, 0.6, 0.5, 0.6)
    high.sets_seen, high.sets_missed = 20, 8
    s_low = answer_surveys(low, P.surveys, ind, np.random.default_rng(0))
    s_high = answer_surveys(high, P.surveys, ind, np.random.default_rng(0))
    assert s_high["tlx_raw"] > s_low["tlx_raw"] + 10  # gains calibrated to the reference levels
    assert s_high["workload_scale"] > s_low["workload_scale"]
    assert s_high["trust_scale"] < s_low["trust_scale"]
    for s in (s_low, s_high):
        assert all(
            0 <= s[f"tlx_{n}"] <= 100 and s[f"tlx_{n}"] % 5 == 0
            for n in ("mental", "physical", "temporal", "performance", "effort", "frustration")
        )
        assert 0 <= s["workload_scale"] <= 20 and 1 <= s["trust_scale"] <= 7


def test_tlx_from_a_driven_trial_rises_with_pace() -> None:
    tlx = {}
    for pace in (1.5, None):
        r = run_loop(_cfg(), 40.0, 12.5, sets=_sets(pace, 40.0) if pace else [])
        tlx[pace] = r.core.survey()["tlx_raw"]  # type: ignore[attr-defined]
    assert tlx[1.5] > tlx[None]


def test_deterministic_for_a_seed_and_individual_for_another() -> None:
    a = run_loop(_cfg(participant_seed=5), 15.0, 12.5, sets=_sets(1.5, 15.0))
    b = run_loop(_cfg(participant_seed=5), 15.0, 12.5, sets=_sets(1.5, 15.0))
    c = run_loop(_cfg(participant_seed=6), 15.0, 12.5, sets=_sets(1.5, 15.0))
    np.testing.assert_array_equal(a.tau_h_nm, b.tau_h_nm)
    np.testing.assert_array_equal(a.pupil_mm, b.pupil_mm)
    assert a.responses == b.responses
    assert not np.array_equal(a.tau_h_nm, c.tau_h_nm)


def test_individuals_drawn_per_population() -> None:
    assert Individual.draw(P, "default", 1) == Individual.draw(P, "default", 1)
    assert Individual.draw(P, "default", 1) != Individual.draw(P, "default", 2)
    older = np.mean([Individual.draw(P, "older", s).perception_delay_s for s in range(40)])
    young = np.mean([Individual.draw(P, "default", s).perception_delay_s for s in range(40)])
    assert older > young
    assert np.mean(
        [Individual.draw(P, "older", s).eyes.baseline_pupil_mm for s in range(40)]
    ) < np.mean([Individual.draw(P, "default", s).eyes.baseline_pupil_mm for s in range(40)])
    with pytest.raises(ValueError, match="unknown population"):
        Individual.draw(P, "martian", 0)


def test_core_contract_outputs() -> None:
    core = ParticipantCore(_cfg(urgency="high", participant_seed=2))
    assert core.name == "driver" and core.period_s == 0.01
    assert core.inputs == (
        "vehicle/state",
        "wheel/state",
        "surveillance/set",
        "surveillance/screen",
    )
    inp = Inputs(core.inputs)
    keys = [k for i in range(100) for k, _ in core.step(i * 0.01, inp)]
    assert keys.count("driver/torque") == 100
    assert 29 <= keys.count("eyes/gaze") <= 31  # 30 Hz
    assert math.isfinite(core.tau_h)


def test_answers_follow_what_the_screen_shows(tmp_path) -> None:
    """With the screen's content (surveillance/screen) the participant's answers are informed:
    most answered sets are right, far above the 50 % of guessing."""
    from masc.lab.trial import run_inprocess
    from masc.runtime.mcaplog import read_log

    cfg = TrialConfig(trial_id="obs", track="gen:3:450", driver="model", autonomy="geometric",
                      obstacles=False, urgency="low", participant_seed=4)  # fmt: skip
    res = run_inprocess(cfg, tmp_path)
    log = list(read_log(tmp_path / "trial.mcap"))
    oc = [m for k, m, _ in log if k == "surveillance/outcome"]
    shown = {m.set_id: m for k, m, _ in log if k == "surveillance/screen"}
    participant = next(c for c in res.cores if c.name == "driver")
    seen = participant._screens
    assert seen and all(seen[i] == (shown[i].threat_area_px > 0) for i in seen)
    answered = [o for o in oc if o.answer is not None]
    assert len(answered) >= 8
    assert sum(o.correct for o in answered) / len(answered) >= 0.6


def test_avoidance_holds_the_offset_lane_until_the_car_has_passed() -> None:
    """The lane change moves the lane it steers for: while the car has not passed the obstacle,
    points beyond the obstacle (the far point) lie on the offset lane; once it is clear, the
    return ramp starts."""
    from masc.runtime.config import load_params
    from services.participant.steering import TwoPointSteering
    from world.steering import SteeringParams
    from world.track import load_track

    d = P.driver
    ind = Individual.draw(P, "default", 0)
    st = TwoPointSteering(d, ind, load_track("1"), load_params("steering", SteeringParams))
    so = 300.0
    st.seen_obstacles.append(so)
    far = so + d.avoid_hold_after_m + 10.0  # on the return ramp of the plain path shape
    assert abs(st.path_offset(far)) < d.avoid_offset_m  # the fixed shape already returns
    assert st.path_offset(far, s_car=so - 20.0) == d.avoid_offset_m  # not yet past: hold
    assert abs(st.path_offset(far, s_car=so + d.avoid_hold_after_m + 1.0)) < d.avoid_offset_m


def test_a_seen_obstacle_cuts_a_glance_away_short() -> None:
    """Looking at the surveillance screen while the car nears an obstacle it saw: it knows where
    the obstacle is from its last look and the time since, and looks back before the lane change
    begins, although no new road frame has come in."""
    core = ParticipantCore(_cfg(obstacles=True, track="1"))
    so = core.track.obstacles_s[0]
    u = 12.5
    s0 = so - 85.0  # seen (within the 90 m preview), lane change starts 60 m before it
    x, y, yaw, _ = core.track.at(s0)
    vs = VehicleState.neutral(x_m=x, y_m=y, yaw_rad=yaw, u_mps=u, s_m=s0)
    inp = Inputs(core.inputs)
    inp.deliver("vehicle/state", vs, 0.0)
    for k in range(60):  # 0.6 s on the road, frames taken in
        core.step(0.01 * k, inp)
    assert so in core.steering.seen_obstacles
    f = core.view.percept
    assert f is not None
    lead = P.driver.avoid_ramp_in_m + P.attention.defer_before_lane_change_s * u
    t_defer = f.t_s + (so - f.s_m - lead) / u  # the car (by its reckoning) reaches the lead
    assert not core._defer(f, t_defer - 0.1)
    assert core._defer(f, t_defer + 0.1)

    # a glance under way is cut short by it, the set staying pending
    att = core.attention
    att.on_screen(10.0, [_sets(6.5, 7.0)[0][1]], 0.0)
    t = 10.0
    while att.target != "surveillance" and t < 13.0:
        att.step(t, 0.01, 0.0, u, False)
        t += 0.01
    assert att.target == "surveillance"
    att.step(t + 0.3, 0.01, 0.0, u, True)
    assert att.target == "driving" and att.task_active()


def test_in_the_offset_lane_its_error_is_from_the_path_it_means_to_drive() -> None:
    """Beside an obstacle, steady in the offset lane, the car is 3.2 m off the centre line where
    it means to be: no lateral error to correct first, the time-to-tolerance rule decides, and a
    glance away is allowed (keeping the eyes on the road until past the obstacle cost an image
    set per obstacle). Before the car is in the offset lane the lane change keeps the eyes."""
    d, a = P.driver, P.attention

    def looked(s0: float, lateral: float) -> ParticipantCore:
        core = ParticipantCore(_cfg(obstacles=True, track="1"))
        so = core.track.obstacles_s[0]
        core.steering.seen_obstacles.append(so)
        x, y, yaw, _ = core.track.at(so + s0)
        yaw_n = yaw + math.pi / 2  # the road's left normal
        vs = VehicleState.neutral(
            x_m=x + lateral * math.cos(yaw_n), y_m=y + lateral * math.sin(yaw_n), yaw_rad=yaw,
            u_mps=12.5, s_m=so + s0,
        )  # fmt: skip
        inp = Inputs(core.inputs)
        inp.deliver("vehicle/state", vs, 0.0)
        for k in range(60):
            core.step(0.01 * k, inp)
        return core

    # 5 m before the obstacle, at the offset, parallel to the road
    core = looked(-5.0, d.avoid_offset_m)
    f = core.view.percept
    assert f is not None
    assert abs(core._lateral_m) < 0.05 and abs(core._lateral_rate) < 0.05
    assert not core._defer(f, f.t_s)
    # the same place on the centre line: 3.2 m off its path, the eyes stay on the road
    core = looked(-5.0, 0.0)
    f = core.view.percept
    assert f is not None and abs(core._lateral_m) > a.defer_lateral_error_m
    assert core._defer(f, f.t_s)
    # half-way into the lane change (on its path): still the lane change's
    s_half = -0.6 * d.avoid_ramp_in_m
    core = looked(s_half, core.steering.path_offset(core.track.obstacles_s[0] + s_half))
    f = core.view.percept
    assert f is not None and abs(core._lateral_m) < 0.05
    assert core._defer(f, f.t_s)


def test_looks_away_only_with_time_to_spare_before_leaving_its_lane() -> None:
    """Occlusion strategy (Godthelp et al. 1984): a car drifting sideways leaves too little time
    to line crossing for a glance, a steady one does not; a glance under way ends when the time
    left, counted down since the last look, reaches the margin."""
    a = P.attention
    s0, u = 150.0, 22.5

    def looked(dpsi: float) -> ParticipantCore:
        core = ParticipantCore(_cfg(track="1"))
        x, y, yaw, _ = core.track.at(s0)
        vs = VehicleState.neutral(x_m=x, y_m=y, yaw_rad=yaw + dpsi, u_mps=u, s_m=s0)
        inp = Inputs(core.inputs)
        inp.deliver("vehicle/state", vs, 0.0)
        for k in range(60):
            core.step(0.01 * k, inp)
        return core

    core = looked(0.0)
    f = core.view.percept
    assert f is not None and core.time_to_tolerance_s(f, f.t_s) == math.inf
    assert not core._defer(f, f.t_s)
    # drifting sideways at the angle that reaches its tolerance in ~1.7 s: less than a glance
    # at this speed plus the margin
    dpsi = math.asin(a.defer_lateral_error_m / (u * 1.7))
    core = looked(dpsi)
    f = core.view.percept
    assert f is not None
    tlc = core.time_to_tolerance_s(f, f.t_s)
    assert tlc == pytest.approx(a.defer_lateral_error_m / (u * math.sin(dpsi)), rel=0.05)
    assert tlc < core.attention.max_glance_s(u) + a.tlc_margin_s
    assert core._defer(f, f.t_s)
    # once away, the same drift is tolerated until the margin is reached
    core.attention.target = "surveillance"
    t_margin = f.t_s + tlc - a.tlc_margin_s
    assert not core._defer(f, t_margin - 0.05)
    assert core._defer(f, t_margin + 0.05)


def test_the_arm_braces_during_an_evasive_manoeuvre() -> None:
    """Co-contraction stiffens the arm during the lane change around an obstacle (the
    participant forces its plan against an autonomy steering back to the centre line); the
    damping grows with the square root, and both relax afterwards."""
    from services.participant.steering import Arm

    d = P.driver
    ind = Individual.draw(P, "default", 0)
    arm = Arm(d, ind, np.random.default_rng(0))
    calm = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    for _ in range(200):
        braced = arm.command(0.01, 0.1, 0.0, 0.0, 0.0, evasive=True)
    assert braced.stiffness_nm_per_rad == pytest.approx(
        calm.stiffness_nm_per_rad * d.evasive_stiffness_scale, rel=1e-3
    )
    assert braced.damping_nm_s_per_rad == pytest.approx(
        calm.damping_nm_s_per_rad * math.sqrt(d.evasive_stiffness_scale), rel=1e-3
    )
    for _ in range(200):
        relaxed = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    assert relaxed.stiffness_nm_per_rad == pytest.approx(calm.stiffness_nm_per_rad, rel=1e-3)


def test_the_grip_eases_with_the_eyes_off_the_road_only_if_set() -> None:
    """off_road_stiffness_scale: while the eyes are off the road the arm's stiffness falls to
    that share (damping with the square root), not during an evasive manoeuvre, and comes back
    with the eyes; at 1 looking away changes nothing."""
    from services.participant.steering import Arm

    ind = Individual.draw(P, "default", 0)
    firm = P.driver.model_copy(update={"off_road_stiffness_scale": 1.0})
    default = Arm(firm, ind, np.random.default_rng(0))
    base = default.command(0.01, 0.1, 0.0, 0.0, 0.0)
    for _ in range(200):
        away = default.command(0.01, 0.1, 0.0, 0.0, 0.0, eyes_on_road=False)
    assert away.stiffness_nm_per_rad == base.stiffness_nm_per_rad

    d = P.driver.model_copy(update={"off_road_stiffness_scale": 0.5})
    arm = Arm(d, ind, np.random.default_rng(0))
    calm = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    for _ in range(200):
        eased = arm.command(0.01, 0.1, 0.0, 0.0, 0.0, eyes_on_road=False)
    assert eased.stiffness_nm_per_rad == pytest.approx(0.5 * calm.stiffness_nm_per_rad, rel=1e-3)
    assert eased.damping_nm_s_per_rad == pytest.approx(
        math.sqrt(0.5) * calm.damping_nm_s_per_rad, rel=1e-3
    )
    for _ in range(200):
        evading = arm.command(0.01, 0.1, 0.0, 0.0, 0.0, evasive=True, eyes_on_road=False)
    assert evading.stiffness_nm_per_rad == pytest.approx(
        calm.stiffness_nm_per_rad * d.evasive_stiffness_scale, rel=1e-3
    )
    for _ in range(200):
        back = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    assert back.stiffness_nm_per_rad == pytest.approx(calm.stiffness_nm_per_rad, rel=1e-3)


def test_the_arms_stiffness_stops_at_its_bound() -> None:
    """arm_stiffness_max_nm_per_rad: the stiffest individuals, braced under full load, hand the
    wheel at most that stiffness (the wheel's impedance message accepts up to 200 Nm/rad); below
    the bound the stiffness is the product of its factors."""
    from schemas.wheel import HumanTorque
    from services.participant.steering import Arm

    stiff = dataclasses.replace(Individual.draw(P, "default", 0), arm_stiffness_scale=2.0)
    unbounded = (
        P.driver.arm_stiffness_nm_per_rad
        * 2.0
        * (1.0 + P.driver.arm_stiffness_load_gain)
        * P.driver.evasive_stiffness_scale
    )
    assert unbounded > HumanTorque.model_fields["arm_stiffness_nm_per_rad"].metadata[1].le
    arm = Arm(P.driver, stiff, np.random.default_rng(0))
    for _ in range(200):
        braced = arm.command(0.01, 0.1, 0.0, 0.0, 1.0, evasive=True)
    assert braced.stiffness_nm_per_rad == P.driver.arm_stiffness_max_nm_per_rad
    calm = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    for _ in range(300):
        calm = arm.command(0.01, 0.1, 0.0, 0.0, 0.0)
    assert calm.stiffness_nm_per_rad == pytest.approx(P.driver.arm_stiffness_nm_per_rad * 2.0)
