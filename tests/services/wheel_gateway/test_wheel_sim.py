"""Simulated wheel dynamics, torque sensor model and the simulated backend."""

from __future__ import annotations

import math

import numpy as np
import pytest

from masc.runtime.config import load_params
from schemas import HumanTorque, unstamped
from services.wheel_gateway import sim_wheel
from services.wheel_gateway.backends import SimulatedWheelBackend
from services.wheel_gateway.params import SimWheelParams, TorqueSensorParams, WheelGatewayParams
from services.wheel_gateway.sim_wheel import Hands, ShaftTorqueSensor, SimWheel

PARAMS = load_params("wheel_gateway", WheelGatewayParams)
W: SimWheelParams = PARAMS.sim_wheel
STEP = round(W.internal_rate_hz * 0.01)  # internal steps per 10 ms


def test_step_response_matches_first_order_solution():
    """Inside the range and well above the friction smoothing speed the model is
    J w' = tau - b w - F_c: w(t) = w_inf (1 - exp(-t b / J)), w_inf = (tau - F_c) / b."""
    wheel = SimWheel(W)
    tau = 0.2
    w_inf = (tau - W.coulomb_friction_nm) / W.damping_nm_s_per_rad
    T = W.inertia_kg_m2 / W.damping_nm_s_per_rad
    for k in range(1, 31):
        wheel.advance(STEP, 0.0, tau)
        t = 0.01 * k
        if t >= 0.1:
            assert wheel.omega == pytest.approx(w_inf * (1 - math.exp(-t / T)), rel=0.02)
    assert abs(wheel.theta) < math.radians(W.end_stop_deg)  # stayed inside the range


def test_human_and_motor_torque_add():
    a, b = SimWheel(W), SimWheel(W)
    a.advance(100, 0.3, 0.2)
    b.advance(100, 0.0, 0.5)
    assert a.theta == pytest.approx(b.theta) and a.omega == pytest.approx(b.omega)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_end_stops_hold_at_90_deg_under_the_largest_torque(sign):
    wheel = SimWheel(W)
    tau_h, tau_ff = sign * 5.0, sign * 2.5  # a person pushing hard plus the motor's peak
    peak = 0.0
    for _ in range(300):
        wheel.advance(STEP, tau_h, tau_ff)
        peak = max(peak, abs(wheel.theta))
    stop = math.radians(W.end_stop_deg)
    static = (abs(tau_h + tau_ff) - W.coulomb_friction_nm) / W.end_stop_stiffness_nm_per_rad
    assert math.copysign(1.0, wheel.theta) == sign
    assert abs(wheel.theta) == pytest.approx(stop + static, abs=math.radians(0.2))
    assert math.degrees(peak) < W.end_stop_deg + 5.0  # a hands-free slam overshoots little
    # released, the stop pushes it back inside the range
    for _ in range(100):
        wheel.advance(STEP, 0.0, 0.0)
    assert abs(wheel.theta) <= stop + 1e-3


def test_new_parameters_take_effect():
    """The laws' floats are built once from the parameters, and again when they change."""
    wheel = SimWheel(W)
    theta = math.radians(W.end_stop_deg - 5.0)
    assert wheel.stop_torque(theta, 0.0) == 0.0
    wheel.p = W.model_copy(update={"end_stop_deg": W.end_stop_deg - 10.0, "internal_rate_hz": 500})
    assert wheel.stop_torque(theta, 0.0) < 0.0 and wheel.h == 1.0 / 500


def test_end_stop_never_pulls_outward():
    wheel = SimWheel(W)
    stop = math.radians(W.end_stop_deg)
    # beyond the stop and moving back in fast: the damper would pull outward, the stop must not
    assert wheel.stop_torque(stop + 0.01, -50.0) == 0.0
    assert wheel.stop_torque(-stop - 0.01, 50.0) == 0.0
    assert wheel.stop_torque(stop + 0.01, 0.0) < 0.0
    assert wheel.stop_torque(-stop - 0.01, 0.0) > 0.0
    assert wheel.stop_torque(stop - 0.01, 10.0) == 0.0


@pytest.mark.parametrize("theta0,omega0", [(0.0, 5.0), (1.4, 6.0), (-1.4, -6.0)])
def test_energy_decays_with_damping(theta0, omega0):
    wheel = SimWheel(W, theta0, omega0)
    energies = [wheel.energy()]
    for _ in range(400):
        wheel.advance(STEP, 0.0, 0.0)
        energies.append(wheel.energy())
    e = np.array(energies)
    # Non-increasing up to the integrator's tiny exchange between kinetic and spring energy.
    assert np.all(np.diff(e) <= 1e-3 * e[0])
    assert e[-1] < 1e-4 * e[0]
    assert abs(wheel.theta) <= math.radians(W.end_stop_deg) + 1e-3


def test_no_damping_no_friction_conserves_energy_roughly():
    # The integrator itself does not dissipate much: the decay above is the damping's.
    p = W.model_copy(
        update={
            "damping_nm_s_per_rad": 0.0,
            "coulomb_friction_nm": 0.0,
            "end_stop_damping_nm_s_per_rad": 0.0,
        }
    )
    wheel = SimWheel(p, 0.0, 3.0)
    e0 = wheel.energy()
    for _ in range(200):
        wheel.advance(STEP, 0.0, 0.0)
    assert wheel.energy() == pytest.approx(e0, rel=0.05)


def test_sensor_noise_is_seeded_and_quantised():
    sp = PARAMS.torque_sensor
    a = [ShaftTorqueSensor(sp, 7).read(0.5) for _ in range(1)]
    s1, s2, s3 = ShaftTorqueSensor(sp, 7), ShaftTorqueSensor(sp, 7), ShaftTorqueSensor(sp, 8)
    x1 = np.array([s1.read(0.5) for _ in range(5000)])
    x2 = np.array([s2.read(0.5) for _ in range(5000)])
    x3 = np.array([s3.read(0.5) for _ in range(5000)])
    assert a[0] == x1[0]
    assert np.array_equal(x1, x2) and not np.array_equal(x1, x3)
    assert np.allclose(np.round(x1 / sp.quantum_nm) * sp.quantum_nm, x1, atol=1e-12)
    assert x1.mean() == pytest.approx(0.5, abs=4 * sp.noise_std_nm / math.sqrt(5000))
    assert x1.std() == pytest.approx(sp.noise_std_nm, rel=0.1)
    assert all(isinstance(v, float) for v in (s1.read(0.1), s3.read(-0.2)))


def test_ideal_sensor_reads_the_human_torque():
    s = ShaftTorqueSensor(TorqueSensorParams(noise_std_nm=0.0, quantum_nm=0.0), 0)
    assert s.read(0.123456) == 0.123456


def human(tau, hands_on=True, **kw):
    return HumanTorque(header=unstamped(), tau_h_nm=tau, hands_on=hands_on, **kw)


def test_backend_stale_driver_means_hands_off():
    quiet = PARAMS.model_copy(
        update={"torque_sensor": TorqueSensorParams(noise_std_nm=0.0, quantum_nm=0.0)}
    )
    b = SimulatedWheelBackend(quiet, seed=1)
    b.read(0.0)
    b.set_driver_input(human(1.0, paddle_left=True, pedal=0.7))
    r = b.read(0.1)
    assert r.tau_h_nm == 1.0 and r.paddle_left and r.pedal == 0.7 and r.angle_rad > 0.0
    b.set_driver_input(None)  # stale
    r = b.read(0.2)
    assert r.tau_h_nm == 0.0 and not r.paddle_left and r.pedal == 0.0
    b.set_driver_input(human(1.0, hands_on=False))
    assert b.read(0.3).tau_h_nm == 0.0


def test_backend_integrates_with_the_torque_applied_before_the_read():
    b = SimulatedWheelBackend(PARAMS, seed=0)
    ref = SimWheel(W)
    b.read(0.0)
    b.apply(0.8, 0.0)
    r = b.read(0.05)
    ref.advance(round(0.05 * W.internal_rate_hz), 0.0, 0.8)
    assert r.angle_rad == pytest.approx(ref.theta) and r.rate_radps == pytest.approx(ref.omega)
    assert b.read(0.05).angle_rad == r.angle_rad  # same instant: no motion
    assert isinstance(r.angle_rad, float) and isinstance(r.rate_radps, float)


def test_backend_close_zeroes_the_motor_and_ignores_later_torque():
    b = SimulatedWheelBackend(PARAMS, seed=0)
    b.apply(2.0, 0.0)
    b.close()
    assert b.tau_ff == 0.0
    b.apply(2.0, 0.01)
    assert b.tau_ff == 0.0
    b.apply(float("nan"), 0.02)
    assert b.tau_ff == 0.0


def test_backend_catch_up_is_bounded_after_a_long_gap():
    b = SimulatedWheelBackend(PARAMS, seed=0)
    b.read(0.0)
    b.apply(0.1, 0.0)
    b.read(100.0)  # 100 s gap: at most max_substeps_per_read integrated, time jumps
    assert b.t == pytest.approx(100.0)


def test_hands_free_slam_at_motor_peak_overshoots_less_than_3_deg():
    wheel = SimWheel(W)
    peak = 0.0
    for _ in range(300):
        wheel.advance(STEP, 0.0, PARAMS.envelope.tau_ff_max_nm)
        peak = max(peak, wheel.theta)
    assert W.end_stop_deg < math.degrees(peak) < W.end_stop_deg + 3.0


def test_hands_impedance_holds_the_wheel_at_its_set_point_against_a_torque():
    """Hands with stiffness K about a set point: the wheel settles where K (set - theta) balances
    the motor torque (static equilibrium), and the last returned torque is the hands' torque."""
    wheel = SimWheel(W)
    hands = Hands(stiffness_nm_per_rad=10.0, damping_nm_s_per_rad=0.6, setpoint_rad=0.2)
    tau_ff = 0.5
    for _ in range(300):
        tau = wheel.advance(STEP, 0.0, tau_ff, hands)
    # friction only shifts the rest point inside its dead band F_c / K
    assert wheel.theta == pytest.approx(0.2 + tau_ff / 10.0, abs=W.coulomb_friction_nm / 10.0)
    assert abs(wheel.omega) < 1e-3
    assert tau == pytest.approx(-tau_ff, abs=W.coulomb_friction_nm + 1e-3)


def test_hands_impedance_at_the_wheel_rate_is_damped_where_a_delayed_spring_rings():
    """A stiff, lightly damped arm on the rim: evaluated at every internal step it settles a step
    of the set point; fed back with a 20 ms delay (the bus loop) the same spring and damper act
    as negative damping and the wheel keeps ringing."""
    k, b, step = 10.0, 0.12, 0.3
    direct = SimWheel(W)
    hands = Hands(k, b, step)
    delayed = SimWheel(W)
    history = [(0.0, 0.0)] * 3  # (theta, omega) seen 2 steps (20 ms) ago
    err_direct, err_delayed = [], []
    for _ in range(400):
        direct.advance(STEP, 0.0, 0.0, hands)
        th, om = history[0]
        delayed.advance(STEP, k * (step - th) - b * om, 0.0)
        history = [*history[1:], (delayed.theta, delayed.omega)]
        err_direct.append(abs(direct.theta - step))
        err_delayed.append(abs(delayed.theta - step))
    late = slice(300, 400)  # after 3 s
    assert max(err_direct[late]) < 0.01
    assert max(err_delayed[late]) > 5 * max(err_direct[late])


def test_hands_strength_bounds_the_torque():
    hands = Hands(stiffness_nm_per_rad=100.0, setpoint_rad=1.0, strength_nm=5.0)
    assert hands.torque(0.0, 0.0, 0.0) == 5.0
    assert hands.torque(-20.0, 1.0, 0.0) == -5.0


def test_backend_applies_the_hands_impedance_of_the_driver_message():
    quiet = PARAMS.model_copy(
        update={"torque_sensor": TorqueSensorParams(noise_std_nm=0.0, quantum_nm=0.0)}
    )
    b = SimulatedWheelBackend(quiet, seed=1)
    b.read(0.0)
    b.set_driver_input(
        human(
            0.0, arm_stiffness_nm_per_rad=10.0, arm_damping_nm_s_per_rad=0.6, arm_setpoint_rad=0.3
        )
    )
    r = None
    for k in range(1, 201):
        r = b.read(0.01 * k)
    assert r is not None and r.angle_rad == pytest.approx(0.3, abs=0.01)
    # the sensor reads the hands' torque, which the spring has relaxed
    assert abs(r.tau_h_nm) < 0.06


def _reference_advance(p: SimWheelParams, th, om, n, tau_h_nm, tau_ff, hands):
    """The module docstring's equations in plain Python floats (the form the compiled substep
    loop replaced): hands law, end stop, friction, semi-implicit Euler."""
    stop = math.radians(p.end_stop_deg)
    h = 1.0 / p.internal_rate_hz

    def law(th, om):
        k, b, sp, strength = hands
        t = tau_h_nm + k * (sp - th) - b * om
        return min(max(t, -strength), strength)

    def accel(th, om, tau_h):
        friction = p.coulomb_friction_nm * math.tanh(om / p.coulomb_smoothing_radps)
        net = tau_h + tau_ff - p.damping_nm_s_per_rad * om - friction
        pen = abs(th) - stop
        st = 0.0
        if pen > 0.0:
            s = 1.0 if th > 0.0 else -1.0
            push = p.end_stop_stiffness_nm_per_rad * pen + p.end_stop_damping_nm_s_per_rad * (
                om * s
            )
            st = -s * max(0.0, push)
        return (net + st) / p.inertia_kg_m2

    tau_h = tau_h_nm
    for _ in range(n):
        if hands:
            tau_h = law(th, om)
        om += h * accel(th, om, tau_h)
        th += h * om
    return th, om, (law(th, om) if hands else tau_h)


@pytest.mark.parametrize("form", ["python", "compiled"])
def test_substeps_give_the_doubles_of_the_equations(form, monkeypatch):
    """The substep loop, in Python and compiled (`use_compiled`, undone after the test), gives
    exactly the doubles of the equations in Python, inside the range and on the end stops, with
    and without hands (a reassociated sum would fail it)."""
    # the Python forms first, whatever an earlier in-process trial of this process switched on
    monkeypatch.setattr(sim_wheel, "_compiled", False)
    for name in ("_hands_law", "_stop_law", "_accel_law", "_advance"):
        f = getattr(sim_wheel, name)
        monkeypatch.setattr(sim_wheel, name, getattr(f, "py_func", f))
    if form == "compiled":
        sim_wheel.use_compiled()
        assert hasattr(sim_wheel._advance, "py_func")  # a numba dispatcher
    else:
        assert not hasattr(sim_wheel._advance, "py_func")
    rng = np.random.default_rng(3)
    for _ in range(100):
        wheel = SimWheel(W, angle_rad=rng.uniform(-2.2, 2.2), rate_radps=rng.normal(0.0, 5.0))
        for _ in range(50):
            arm = None
            if rng.random() < 0.7:
                arm = (
                    rng.uniform(0, 100),
                    rng.uniform(0, 3),
                    rng.uniform(-1, 1),
                    rng.uniform(5, 50),
                )
            tau, ff, n = float(rng.normal(0, 5)), float(rng.normal(0, 3)), int(rng.integers(0, 15))
            want = _reference_advance(W, wheel.theta, wheel.omega, n, tau, ff, arm)
            got = wheel.advance(n, tau, ff, Hands(*arm) if arm else None)
            assert (wheel.theta, wheel.omega, got) == want
            assert all(type(v) is float for v in (wheel.theta, wheel.omega, got))
