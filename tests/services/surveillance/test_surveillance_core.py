"""SurveillanceCore on the bus contract: paddles, responses, schedule by station or time, idle."""

from __future__ import annotations

import itertools

import pytest

import schemas
from masc.runtime.core import Inputs
from schemas import Header, SurveillanceOutcome, SurveillanceSet, VehicleState, WheelState
from schemas.surveillance import SurveillanceResponse
from services.surveillance.core import SurveillanceCore
from services.surveillance.params import load

P = load()
DT = 0.05


def stamp(t: float, seq: int, source: str) -> Header:
    return Header(t_mono_ns=0, t_sim_s=t, seq=seq, valid=True, trial_id="t", source=source)


def vehicle(t: float, s: float, seq: int, finished: bool = False) -> VehicleState:
    return VehicleState.neutral(
        header=stamp(t, seq, "vehicle"), x_m=s, u_mps=15.0, s_m=s, finished=finished, distance_m=s
    )


def wheel(t: float, seq: int, left: bool = False, right: bool = False) -> WheelState:
    return WheelState.neutral(
        header=stamp(t, seq, "wheel_gateway"), paddle_left=left, paddle_right=right
    )


def response(t: float, seq: int, set_id: int, answer: str) -> SurveillanceResponse:
    return SurveillanceResponse(
        header=stamp(t, seq, "driver"), set_id=set_id, answer=answer, input="model"
    )


class Rig:
    """Steps a core at its period, collecting what it publishes."""

    def __init__(self, core: SurveillanceCore) -> None:
        self.core = core
        self.inp = Inputs(core.inputs)
        self.k = 0
        self.out: list[tuple[float, str, schemas.Message]] = []

    @property
    def t(self) -> float:
        return self.k * DT

    def step(self) -> list[tuple[str, schemas.Message]]:
        outs = self.core.step(self.t, self.inp)
        self.out += [(self.t, k, m) for k, m in outs]
        self.k += 1
        return outs

    def run_until(self, t_end: float, before_step=None) -> None:
        while self.t <= t_end + 1e-9 and not self.core.done():
            if before_step:
                before_step(self)
            self.step()

    def sets(self, phase: str = "set") -> list[SurveillanceSet]:
        seen, res = set(), []
        for _, k, m in self.out:
            if k == "surveillance/set" and m.phase == phase and m.set_id not in seen:
                seen.add(m.set_id)
                res.append(m)
        return res

    def outcomes(self) -> list[SurveillanceOutcome]:
        return [m for _, k, m in self.out if k == "surveillance/outcome"]

    def current_set(self) -> SurveillanceSet:
        return [m for _, k, m in self.out if k == "surveillance/set"][-1]


def time_core(**cfg) -> SurveillanceCore:
    c = schemas.TrialConfig(**{"urgency": "high", "max_time_s": 30.0, **cfg})
    return SurveillanceCore(c, schedule_by="time")


def test_contract():
    c = time_core()
    assert c.name == "surveillance" and c.period_s == 0.05
    assert c.inputs == ("vehicle/state", "wheel/state", "surveillance/response")
    assert c.outputs == ("surveillance/set", "surveillance/outcome", "surveillance/screen")
    for key in c.inputs + c.outputs:
        assert key in schemas.TOPICS
    assert all(schemas.TOPICS[k].may_publish(c.name) for k in c.outputs)


def test_surveillance_only_mode_schedules_by_time_and_ends():
    rig = Rig(time_core(pace_schedule=["high", "low"], max_time_s=40.0))
    rig.run_until(60.0)
    assert rig.core.done() and rig.t < 40.0 + 2 * DT
    shown = rig.sets()
    assert shown[0].onset_s == pytest.approx(P.first_set_delay_s)
    for s in shown:
        assert s.urgency == ("high" if s.onset_s < 20.0 else "low")
        assert s.deadline_s == pytest.approx(s.onset_s + s.pace_s)
    assert {s.urgency for s in shown} == {"high", "low"}
    assert rig.current_set().phase == "idle"
    # No answers: every scored set timed out and counts as incorrect.
    outs = rig.outcomes()
    assert outs and all(o.timed_out and not o.correct for o in outs)
    assert rig.core.summary().detection_accuracy_pct == 0.0


def test_schedule_switches_at_mid_track_station():
    cfg = schemas.TrialConfig(urgency="high", pace_schedule=["high", "low"], track="1")
    core = SurveillanceCore(cfg)
    length = core.track_length_m
    assert length is not None and length > 500.0
    speed = 15.0
    seq = [0]

    def drive(r: Rig) -> None:
        seq[0] += 1
        s = min(speed * r.t, length)
        r.inp.deliver("vehicle/state", vehicle(r.t, s, seq[0], finished=s >= length), r.t)

    rig = Rig(core)
    rig.run_until(length / speed + 1.0, before_step=drive)
    assert core.done()
    shown = rig.sets()
    assert len(shown) > 10
    for s in shown:
        station = speed * s.onset_s
        want = "high" if station < length / 2 else "low"
        assert s.urgency == want, (s.set_id, station, length / 2)
        assert s.pace_s == (1.5 if want == "high" else 6.5)
    highs = [s for s in shown if s.urgency == "high"]
    lows = [s for s in shown if s.urgency == "low"]
    assert highs and lows and max(h.onset_s for h in highs) < min(lo.onset_s for lo in lows)


def test_driving_mode_waits_for_the_vehicle_to_move():
    core = SurveillanceCore(schemas.TrialConfig(urgency="low"), track_length_m=1200.0)
    rig = Rig(core)

    def parked(r: Rig) -> None:
        r.inp.deliver("vehicle/state", vehicle(r.t, 0.0, r.k + 1), r.t)

    rig.run_until(5.0, before_step=parked)
    assert rig.sets() == [] and rig.current_set().phase == "idle"


def test_paddles_answer_on_rising_edges_only():
    rig = Rig(time_core(urgency="low"))
    seq = [0]

    def feed(*states):
        for left, right in states:
            seq[0] += 1
            rig.inp.deliver("wheel/state", wheel(rig.t, seq[0], left, right), rig.t)

    feed((False, True))  # held when the stream starts: no press
    rig.run_until(1.5)
    first = rig.sets()[0]
    feed((False, True))  # still held: no edge
    rig.step()
    assert rig.outcomes() == []
    feed((False, False), (False, True))  # release, press: danger at this sample
    rig.step()
    (out,) = rig.outcomes()
    assert out.set_id == first.set_id and out.answer == "danger" and out.answer_input == "paddle"
    assert out.correct == (first.truth == "danger")
    feed((True, False))  # the left paddle afterwards: a repeat, ignored
    rig.step()
    assert len(rig.outcomes()) == 1
    assert [i.reason for i in rig.core.ignored] == ["repeat"]


def test_both_paddles_at_once_is_ambiguous():
    rig = Rig(time_core(urgency="low"))
    rig.inp.deliver("wheel/state", wheel(0.0, 1), 0.0)
    rig.run_until(1.5)
    rig.inp.deliver("wheel/state", wheel(rig.t, 2, True, True), rig.t)
    rig.step()
    assert rig.outcomes() == [] and rig.core.ambiguous_paddle_presses == 1


def test_paddle_press_is_timed_by_its_stamp():
    rig = Rig(time_core(urgency="high"))
    rig.run_until(1.0)
    s = rig.sets()[0]
    rig.run_until(s.onset_s + 0.45)
    # Pressed 0.42 s after onset, delivered with the next step (at onset + 0.5 s).
    rig.inp.deliver("wheel/state", wheel(s.onset_s + 0.40, 1), rig.t)
    rig.inp.deliver("wheel/state", wheel(s.onset_s + 0.42, 2, left=True), rig.t)
    rig.run_until(1.6)
    (out,) = rig.outcomes()
    assert out.response_time_s == pytest.approx(0.42)


def test_response_stamped_in_time_counts_even_if_received_after_the_deadline():
    rig = Rig(time_core(urgency="high"))
    rig.run_until(s_end := P.first_set_delay_s + 1.45)
    s = rig.sets()[0]
    assert rig.t >= s.deadline_s  # the next step is past the deadline
    rig.inp.deliver(
        "surveillance/response", response(s.deadline_s - 0.01, 1, s.set_id, s.truth), s_end
    )
    rig.step()
    (out,) = rig.outcomes()
    assert out.correct and not out.timed_out and out.answer_input == "model"


def test_response_stamped_after_the_deadline_is_late():
    rig = Rig(time_core(urgency="high"))
    rig.run_until(1.0)
    s = rig.sets()[0]
    while rig.t < s.deadline_s + 0.1:
        rig.step()
    rig.inp.deliver(
        "surveillance/response", response(s.deadline_s + 0.02, 1, s.set_id, s.truth), rig.t
    )
    rig.step()
    (out,) = rig.outcomes()
    assert out.timed_out and not out.correct
    assert [i.reason for i in rig.core.ignored] in (["late"], ["stale"])


def test_messages_are_valid_and_carry_truth_for_the_log():
    rig = Rig(time_core(urgency="high", max_time_s=10.0))
    rig.run_until(12.0)
    for _, key, msg in rig.out:
        spec = schemas.TOPICS[key]
        assert isinstance(msg, spec.type)
        spec.type.model_validate_json(msg.model_dump_json())
    assert all(s.truth in ("danger", "clear") for s in rig.sets())
    # transitions follow every scored set
    assert {t.set_id for t in rig.sets("transition")} == {o.set_id for o in rig.outcomes()}


def test_current_state_is_republished_for_late_subscribers():
    rig = Rig(time_core(urgency="low"))
    rig.run_until(P.first_set_delay_s + P.pace_low_s - 0.1)
    first_set = [(t, m) for t, k, m in rig.out if k == "surveillance/set" and m.phase == "set"]
    times = [t for t, _ in first_set]
    assert len(times) >= int(P.pace_low_s / P.republish_s)
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert all(g == pytest.approx(P.republish_s, abs=DT + 1e-9) for g in gaps)


def test_urgency_none_is_idle_at_low_rate():
    core = SurveillanceCore(schemas.TrialConfig(urgency="none", pace_schedule=["high"]))
    rig = Rig(core)
    rig.run_until(10.0)
    msgs = [m for _, k, m in rig.out]
    assert msgs and all(isinstance(m, SurveillanceSet) and m.phase == "idle" for m in msgs)
    assert len(msgs) <= 10.0 / P.idle_republish_s + 1
    assert rig.outcomes() == [] and not core.done()


def test_shutdown_leaves_the_screen_idle_and_drops_the_open_set():
    rig = Rig(time_core(urgency="low"))
    rig.run_until(2.0)
    ((key, msg),) = rig.core.shutdown(rig.t)
    assert key == "surveillance/set" and msg.phase == "idle"
    assert rig.core.task.unscored_sets == 1 and rig.outcomes() == []


def test_screen_describes_what_is_drawn():
    """surveillance/screen: threat size and contrast > 0 exactly for danger sets, smaller for
    harder sets; it carries no truth label."""
    from masc.runtime.core import Inputs
    from schemas import SurveillanceScreen

    assert "truth" not in SurveillanceScreen.model_fields
    c = SurveillanceCore(schemas.TrialConfig(urgency="high", seed=3), schedule_by="time")
    inp = Inputs(c.inputs)
    sets, screens = {}, {}
    for k in range(800):
        for key, msg in c.step(k * 0.05, inp):
            if key == "surveillance/set" and msg.phase == "set":
                sets[msg.set_id] = msg
            elif key == "surveillance/screen":
                screens[msg.set_id] = msg
    assert len(screens) >= 5 and set(screens) <= set(sets)
    for sid, scr in screens.items():
        drawn = scr.threat_area_px > 0 and scr.threat_contrast > 0
        assert drawn == (sets[sid].truth == "danger")
    easy = c._screen_msg(type("S", (), {"set_id": 0, "difficulty": 0.0, "truth": "danger"})(), True)
    hard = c._screen_msg(type("S", (), {"set_id": 0, "difficulty": 1.0, "truth": "danger"})(), True)
    assert hard.threat_area_px < easy.threat_area_px and hard.threat_contrast < easy.threat_contrast
