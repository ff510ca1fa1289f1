"""The compiled 14-DoF plant on its own: static loads, tyre model, stability of the 1 kHz step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.vehicle import model as vm
from services.vehicle.params import load_vehicle_params

# Spec section 3 (research group's 3-DoF HMMWV data): static axle loads.
SPEC_FZF0_N = 13680.0
SPEC_FZR0_N = 12696.0


@pytest.fixture(scope="module")
def params():
    return load_vehicle_params()


@pytest.fixture(scope="module")
def prm(params):
    arr = vm.pack_params(params)
    vm.warm_up(arr)
    return arr


def _settle(params, prm, y, seconds, delta=0.0, td=None, tb=None):
    out = np.zeros(vm.N_OUT)
    td = np.zeros(4) if td is None else td
    tb = np.zeros(4) if tb is None else tb
    steps = round(seconds / 0.01)
    for _ in range(steps):
        assert vm.advance(y, delta, td, tb, prm, 10, params.integration.step_s, out)
    return out


def test_params_load_with_units_and_bounds(params):
    assert params.body.mass_kg == pytest.approx(2688.7)
    assert params.tyre.FZ0_n == pytest.approx(35000.0)
    assert params.integration.step_s == pytest.approx(0.001)
    with pytest.raises(ValueError):
        load_vehicle_params({"body": {"mass_kgs": 1.0}})  # unknown key: extra forbidden
    with pytest.raises(ValueError):
        load_vehicle_params({"body": {"mass_kg": -1.0}})


def test_static_loads_sum_to_weight_and_match_spec_axle_split(params, prm):
    y = vm.initial_state(params, 0.0, 0.0, 0.0, 0.0)
    out = _settle(params, prm, y, 2.0)
    fz = out[vm.O_FZ0 : vm.O_FZ0 + 4]
    mg = params.body.mass_kg * params.body.gravity_mps2
    assert fz.sum() == pytest.approx(mg, rel=1e-6)
    front, rear = fz[0] + fz[1], fz[2] + fz[3]
    # Left/right symmetric at rest.
    assert fz[0] == pytest.approx(fz[1], rel=1e-9)
    assert fz[2] == pytest.approx(fz[3], rel=1e-9)
    # The spec's FzF0/FzR0 imply la = 1.589 m while its la is 1.5775 m; the plant keeps la/lb,
    # which puts 95 N (0.7 %) more on the front axle (docs/vehicle.md).
    assert front == pytest.approx(SPEC_FZF0_N, rel=0.01)
    assert rear == pytest.approx(SPEC_FZR0_N, rel=0.01)
    L = params.body.cog_to_front_axle_m + params.body.cog_to_rear_axle_m
    assert front == pytest.approx(mg * params.body.cog_to_rear_axle_m / L, rel=1e-6)
    # At rest nothing moves.
    assert abs(y[vm.X]) < 1e-9 and abs(y[vm.U]) < 1e-9 and abs(y[vm.PHI]) < 1e-12


def test_lateral_tyre_matches_spec_cornering_stiffness(params, prm):
    """Two tyres at half the spec's axle load give the spec's linear axle cornering stiffness
    (front -84138 N/rad, rear -78126 N/rad), and the right tyre mirrors the left one."""
    a = 1e-3
    for axle_load, c_spec in ((SPEC_FZF0_N, -84138.0), (SPEC_FZR0_N, -78126.0)):
        fz = axle_load / 2.0
        fy = [vm.tyre_forces(fz, s * a, 0.0, lf, prm)[1] for lf in (True, False) for s in (1, -1)]
        left, right = fy[0] - fy[1], fy[2] - fy[3]
        c_axle = (left + right) / (2 * a)
        assert c_axle == pytest.approx(c_spec, rel=0.01)
    # Mirror: the pair produces no net side force at zero slip.
    fz = 6800.0
    fl = vm.tyre_forces(fz, 0.0, 0.0, True, prm)[1]
    fr = vm.tyre_forces(fz, 0.0, 0.0, False, prm)[1]
    assert fl + fr == pytest.approx(0.0, abs=1e-9)
    assert fl != 0.0  # the spec's shifts PHY/PVY are in the model


def test_tyre_signs_saturation_and_combined_slip(params, prm):
    fz = 6800.0
    # Sliding left (alpha > 0) gives a force to the right; driving slip gives forward force.
    assert vm.tyre_forces(fz, 0.05, 0.0, True, prm)[1] < 0.0
    assert vm.tyre_forces(fz, 0.0, 0.05, True, prm)[0] > 0.0
    assert vm.tyre_forces(fz, 0.0, -0.05, True, prm)[0] < 0.0
    # Peak forces are bounded by the friction coefficients times the load.
    fy_peak = max(abs(vm.tyre_forces(fz, a, 0.0, True, prm)[1]) for a in np.linspace(0, 1.2, 200))
    mu_y = params.tyre.PDY1 + params.tyre.PDY2 * (fz - params.tyre.FZ0_n) / params.tyre.FZ0_n
    assert fy_peak <= 1.05 * mu_y * fz
    assert fy_peak >= 0.9 * mu_y * fz
    # Combined slip reduces each force below its pure-slip value.
    fy_pure = abs(vm.tyre_forces(fz, 0.1, 0.0, True, prm)[1])
    fx_pure = abs(vm.tyre_forces(fz, 0.0, 0.1, True, prm)[0])
    fx_c, fy_c = vm.tyre_forces(fz, 0.1, 0.1, True, prm)
    assert abs(fy_c) < 0.8 * fy_pure
    assert abs(fx_c) < 0.9 * fx_pure
    # Zero load, zero force.
    assert vm.tyre_forces(0.0, 0.1, 0.1, True, prm) == (0.0, 0.0)


def test_perturbations_of_the_stiff_modes_decay_at_1khz(params, prm):
    """Wheel hop (~15 Hz, heavily damped), heave, roll and pitch: displaced from equilibrium,
    the semi-implicit 1 kHz step returns to it without growing oscillation."""
    y = vm.initial_state(params, 0.0, 0.0, 0.0, 20.0)
    y[vm.ZU0 : vm.ZU0 + 4] = (0.02, -0.015, 0.01, -0.02)
    y[vm.WU0 : vm.WU0 + 4] = (0.5, -0.5, 0.3, 0.0)
    y[vm.ZS], y[vm.PHI], y[vm.THETA] = 0.03, 0.02, -0.01
    td = np.full(4, params.tyre.rolling_resistance * 6600.0 * params.tyre.radius_m)
    out = _settle(params, prm, y, 0.05, td=td)
    amp_early = np.abs(y[vm.ZU0 : vm.ZU0 + 4]).max()
    out = _settle(params, prm, y, 5.0, td=td)
    assert np.abs(y[vm.ZU0 : vm.ZU0 + 4]).max() < 0.05 * max(amp_early, 1e-3)
    assert abs(y[vm.PHI]) < 1e-4 and abs(y[vm.THETA]) < 1e-3 and abs(y[vm.ZS]) < 1e-3
    mg = params.body.mass_kg * params.body.gravity_mps2
    assert out[vm.O_FZ0 : vm.O_FZ0 + 4].sum() == pytest.approx(mg, rel=1e-3)
    # Wheel spin locked to road speed (free rolling), no drift sideways.
    assert np.allclose(y[vm.OM0 : vm.OM0 + 4] * params.tyre.radius_m, y[vm.U], rtol=0.01)
    assert abs(y[vm.V]) < 1e-3 and abs(y[vm.R]) < 1e-4


def test_wheel_spin_is_stable_at_low_speed_with_full_brake_and_drive(params, prm):
    """The linearly implicit wheel-spin update stays stable where explicit Euler would not
    (low speed, slip stiffness over the slip-speed floor), and brakes never reverse a wheel."""
    y = vm.initial_state(params, 0.0, 0.0, 0.0, 1.0)
    out = np.zeros(vm.N_OUT)
    tb = np.full(4, params.driveline.brake_torque_max_nm)
    z4 = np.zeros(4)
    for _ in range(300):
        assert vm.advance(y, 0.0, z4, tb, prm, 10, params.integration.step_s, out)
        assert np.all(y[vm.OM0 : vm.OM0 + 4] >= 0.0)
    assert abs(y[vm.U]) < 0.01  # stopped and held
    td = np.full(4, 3000.0)  # far above grip at standstill: wheels spin, vehicle accelerates
    for _ in range(100):
        assert vm.advance(y, 0.0, td, z4, prm, 10, params.integration.step_s, out)
    assert 0.0 < y[vm.U] < 12.0
    assert np.all(np.isfinite(y))
    assert math.isfinite(out[vm.O_AX]) and out[vm.O_AX] < 1.1 * 9.81
