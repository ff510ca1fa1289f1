"""WheelGatewayCore: the envelope and watchdog wired to messages, trackers and a backend."""

from __future__ import annotations

import itertools
import math

import pytest

from masc.runtime.config import load_params
from masc.runtime.core import Inputs
from schemas import TOPICS, HumanTorque, TrialConfig, WheelCommand, WheelState, unstamped
from services.wheel_gateway.backends import SimulatedWheelBackend, WheelReading
from services.wheel_gateway.core import WheelGatewayCore
from services.wheel_gateway.params import WheelGatewayParams

PARAMS = load_params("wheel_gateway", WheelGatewayParams)
ENV = PARAMS.envelope
DT = 0.01


def command(tau, engage, valid=None):
    valid = engage if valid is None else valid  # the arbiter's convention: valid = engage
    return WheelCommand(header=unstamped(valid=valid), tau_ff_nm=tau, engage=engage)


class Loop:
    """Steps a core the way the shells do: deliver, then step at t."""

    def __init__(self, core: WheelGatewayCore | None = None) -> None:
        self.core = core or WheelGatewayCore(TrialConfig(seed=3))
        self.inp = Inputs(self.core.inputs, self.core.deadlines)
        self.k = 0
        self.states: list[tuple[float, WheelState]] = []

    @property
    def t(self) -> float:
        return self.k * DT

    def step(self, cmd: WheelCommand | None = None, human: HumanTorque | None = None) -> WheelState:
        t = self.t
        if cmd is not None:
            self.inp.deliver("wheel/command", cmd, t)
        if human is not None:
            self.inp.deliver("driver/torque", human, t)
        out = self.core.step(t, self.inp)
        assert [k for k, _ in out] == ["wheel/state"]
        state = out[0][1]
        assert isinstance(state, WheelState)
        self.states.append((t, state))
        self.k += 1
        return state

    def engage(self, tau=0.0):
        self.step(command(tau, False))
        s = self.step(command(tau, True))
        assert s.engaged
        return s


def hands(tau=0.0, **kw):
    return HumanTorque(header=unstamped(), tau_h_nm=tau, hands_on=True, **kw)


def test_core_contract():
    c = WheelGatewayCore(TrialConfig())
    assert c.name == "wheel_gateway" and c.period_s == 0.01
    assert c.inputs == ("wheel/command", "driver/torque", "system/estop", "system/heartbeat")
    assert c.outputs == ("wheel/state",)
    assert c.deadlines["wheel/command"] == TOPICS["wheel/command"].deadline_s
    assert all(TOPICS[k].may_publish(c.name) for k in c.outputs)
    assert isinstance(c.backend, SimulatedWheelBackend) and c.backend.name == "sim"


def test_params_override_dict():
    c = WheelGatewayCore(
        TrialConfig(), params={"envelope": {"tau_ff_max_nm": 1.0, "window_max_change_nm": 1.0}}
    )
    assert c.p.envelope.tau_ff_max_nm == 1.0


def test_not_engaged_by_default_and_after_a_new_core():
    loop = Loop()
    for _ in range(30):
        s = loop.step(command(2.0, True), hands())
        assert not s.engaged and s.tau_ff_applied_nm == 0.0
    loop.step(command(2.0, False))
    held = [loop.step(command(2.0, True)) for _ in range(40)]
    assert held[-1].engaged and held[-1].tau_ff_applied_nm == pytest.approx(2.0)
    fresh = Loop()  # restart: a new core sees the same engage=True stream
    for _ in range(30):
        s = fresh.step(command(2.0, True), hands())
        assert not s.engaged and s.tau_ff_applied_nm == 0.0


def test_arbiter_style_start_engages():
    """The arbiter sends engage=False (valid False) until its plan and the wheel are fresh, then
    engage=True: that is a rising edge."""
    loop = Loop()
    for _ in range(5):
        assert not loop.step(command(0.0, False), hands()).engaged
    assert loop.step(command(0.5, True), hands()).engaged


def test_invalid_command_releases():
    loop = Loop()
    loop.engage()
    for _ in range(30):
        loop.step(command(1.0, True), hands())
    s = loop.step(command(1.0, True, valid=False), hands())
    assert not s.engaged and not s.watchdog_tripped
    assert s.tau_ff_applied_nm == pytest.approx(1.0 - ENV.rate_down_nm_per_s * DT)


def test_watchdog_ramps_to_zero_within_deadline_plus_ramp():
    loop = Loop()
    loop.engage()
    for _ in range(40):
        loop.step(command(ENV.tau_ff_max_nm, True), hands())
    t_last = loop.t - DT
    assert loop.states[-1][1].tau_ff_applied_nm == pytest.approx(ENV.tau_ff_max_nm)
    zero_at = tripped_at = None
    for _ in range(50):  # the arbiter is gone
        s = loop.step(human=hands())
        if s.watchdog_tripped and tripped_at is None:
            tripped_at = loop.t - DT
            assert not s.engaged
        if s.tau_ff_applied_nm == 0.0 and zero_at is None:
            zero_at = loop.t - DT
    assert tripped_at is not None and zero_at is not None
    assert tripped_at - t_last <= ENV.command_deadline_s + DT + 1e-9
    ramp = ENV.tau_ff_max_nm / ENV.rate_down_nm_per_s
    assert zero_at - t_last <= ENV.command_deadline_s + ramp + DT + 1e-9
    applied = [st.tau_ff_applied_nm for _, st in loop.states[41:]]
    assert all(b <= a for a, b in itertools.pairwise(applied))  # monotone ramp
    # it comes back still saying engage=True: no torque until a fresh rising edge
    for _ in range(10):
        s = loop.step(command(2.0, True), hands())
        assert not s.engaged and s.tau_ff_applied_nm == 0.0 and not s.watchdog_tripped
    loop.step(command(2.0, False), hands())
    assert loop.step(command(2.0, True), hands()).engaged


def test_no_command_at_all_reports_a_tripped_watchdog():
    s = Loop().step(human=hands())
    assert s.watchdog_tripped and not s.engaged and s.tau_ff_applied_nm == 0.0


def test_driver_torque_above_allowance_winds_down_through_the_sensor():
    loop = Loop()
    loop.engage()
    for _ in range(30):
        loop.step(command(2.0, True), hands(0.0))
    before = loop.states[-1][1].tau_ff_applied_nm
    s = loop.step(command(2.0, True), hands(ENV.driver_allowance_nm + 0.5))
    assert s.engaged and s.tau_ff_applied_nm == pytest.approx(before - ENV.rate_down_nm_per_s * DT)
    assert s.tau_h_nm == pytest.approx(ENV.driver_allowance_nm + 0.5, abs=0.06)


def test_stale_driver_is_hands_off_and_motor_turns_the_wheel():
    loop = Loop()
    loop.step(command(0.0, False), hands(0.0, paddle_right=True, pedal=1.0))
    s = loop.step(command(1.0, True), hands(0.0, paddle_right=True, pedal=1.0))
    assert s.paddle_right and s.pedal == 1.0
    for _ in range(30):
        s = loop.step(command(1.0, True))  # no driver messages from now on
    assert not s.paddle_right and s.pedal == 0.0
    assert abs(s.tau_h_nm) < 6 * PARAMS.torque_sensor.noise_std_nm  # sensor noise only
    assert s.angle_rad > 0.05 and s.rate_radps > 0.0  # tau_ff = +1 Nm turns it left


def test_wheel_state_floats_are_python_floats_and_validate():
    loop = Loop()
    loop.engage(0.3)
    for _ in range(20):
        s = loop.step(command(0.3, True), hands(0.2))
    for f in ("angle_rad", "rate_radps", "tau_h_nm", "tau_ff_applied_nm", "pedal"):
        assert type(getattr(s, f)) is float
    WheelState.model_validate(s.model_dump())
    assert s.backend == "sim" and s.header.valid


def test_shutdown_zeroes_the_motor_and_publishes_a_final_state():
    loop = Loop()
    loop.engage()
    for _ in range(40):
        loop.step(command(2.0, True), hands())
    out = loop.core.shutdown(loop.t)
    assert [k for k, _ in out] == ["wheel/state"]
    final = out[0][1]
    assert final.tau_ff_applied_nm == 0.0 and not final.engaged
    backend = loop.core.backend
    assert isinstance(backend, SimulatedWheelBackend) and backend.tau_ff == 0.0 and backend.closed
    assert loop.core.shutdown(loop.t) == []  # idempotent
    assert loop.core.step(loop.t + DT, loop.inp) == []


class NoSensorBackend(SimulatedWheelBackend):
    """A wheel whose torque sensor is missing (as the G29 alone)."""

    name = "no-sensor"

    def read(self, t_s: float) -> WheelReading:
        r = super().read(t_s)
        return WheelReading(r.angle_rad, r.rate_radps, 0.0, False, False, 0.0, tau_h_ok=False)


def test_without_a_torque_reading_the_motor_never_engages():
    core = WheelGatewayCore(TrialConfig(), backend=NoSensorBackend(PARAMS))
    loop = Loop(core)
    loop.step(command(0.0, False))
    for _ in range(20):
        s = loop.step(command(2.0, True))
        assert not s.engaged and s.tau_ff_applied_nm == 0.0
    assert not s.header.valid and s.backend == "no-sensor"


class WildBackend(SimulatedWheelBackend):
    name = "wild"

    def read(self, t_s: float) -> WheelReading:
        return WheelReading(math.nan, 1e6, -1e3, True, False, 7.0)


def test_out_of_range_readings_are_saturated_and_flagged():
    loop = Loop(WheelGatewayCore(TrialConfig(), backend=WildBackend(PARAMS)))
    s = loop.step(command(0.0, False))
    assert s.angle_rad == 0.0 and s.rate_radps == 100.0 and s.tau_h_nm == -50.0
    assert s.pedal == 1.0 and not s.header.valid


def test_params_instance_is_used_as_is():
    p = PARAMS.model_copy(update={"envelope": ENV.model_copy(update={"command_deadline_s": 0.2})})
    c = WheelGatewayCore(TrialConfig(), params=p)
    assert c.p is p and c.deadlines["wheel/command"] == 0.2


def test_emergency_stop_zeroes_at_once_and_needs_a_fresh_edge():
    from schemas import EmergencyStop

    c = WheelGatewayCore(TrialConfig())
    inp = Inputs(c.inputs, c.deadlines)

    def step(k, engage=True, tau=2.0):
        t = k * 0.01
        inp.deliver(
            "wheel/command",
            WheelCommand(header=unstamped(valid=engage), tau_ff_nm=tau, engage=engage),
            t,
        )
        inp.deliver("driver/torque", hands(0.0, resume=k == 150), t)
        (_, st) = c.step(t, inp)[0]
        inp.clear_queues()
        return st

    step(0, engage=False)
    for k in range(1, 60):
        st = step(k)
    assert st.engaged and st.tau_ff_applied_nm > 1.0
    inp.deliver("system/estop", EmergencyStop(header=unstamped(), active=True), 0.6)
    st = step(60)
    assert st.tau_ff_applied_nm == 0.0 and not st.engaged and st.estop  # at once, not ramped
    for k in range(61, 100):
        assert step(k).tau_ff_applied_nm == 0.0
    inp.deliver("system/estop", EmergencyStop(header=unstamped(), active=False), 1.0)
    st = step(100)
    assert not st.engaged and not st.estop, "released: engaging again needs a fresh edge"
    step(101, engage=False)
    assert step(102).engaged
    assert step(150).resume_button  # the simulated participant's resume press reaches the state


def test_supervisor_lost_zeroes_the_torque_and_ends_the_process():
    """The supervisor's heartbeat stops (hung or killed without its children noticing): after
    SUPERVISOR_LOST_AFTER_S the motor is released and the torque is 0; 0.2 s later the core asks
    its process to end. Before the supervisor has ever beaten nothing happens (a bench run)."""
    from masc.runtime.heartbeat import SUPERVISOR, SUPERVISOR_LOST_AFTER_S
    from schemas import Heartbeat

    loop = Loop()
    loop.step(hands(0.0))
    loop.engage(1.0)
    beat = Heartbeat(header=unstamped(), process=SUPERVISOR, pid=1)
    last_beat = None
    for _ in range(int(1.0 / DT)):  # beating: the motor pushes
        if loop.k % 20 == 0:
            loop.inp.deliver("system/heartbeat", beat, loop.t)
            last_beat = loop.t
        s = loop.step(command(1.0, True))
        assert s.engaged and not loop.core.exit_requested
    assert s.tau_ff_applied_nm > 0.5
    while loop.t - last_beat <= SUPERVISOR_LOST_AFTER_S:  # silent, but not yet for long
        s = loop.step(command(1.0, True))
        assert s.engaged
    s = loop.step(command(1.0, True))
    assert not s.engaged and s.tau_ff_applied_nm == 0.0, "released at once"
    t_lost = loop.t
    while loop.t - t_lost < 0.25:
        s = loop.step(command(1.0, True))
        assert not s.engaged and s.tau_ff_applied_nm == 0.0
    assert loop.core.exit_requested
    # a core that never heard a supervisor (a bench run, a replay) is not affected
    alone = Loop()
    alone.step(hands(0.0))
    alone.engage(1.0)
    for _ in range(int(3.0 / DT)):
        s = alone.step(command(1.0, True))
    assert s.engaged and not alone.core.exit_requested
