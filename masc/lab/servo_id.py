"""Identification of the steering servo as the NMPC sees it: plan delta_a(t) -> road-wheel angle.

The chain between the autonomy's plan and the tyres is the arbiter's PID on delta_a - delta_c
(spec gains), the wheel gateway's torque envelope, the force-feedback wheel (inertia, damping,
Coulomb friction) and the vehicle's steering (hand-wheel angle / ratio, actuator lag). This module
drives exactly those cores in process (the real arbiter, wheel gateway and vehicle; hands-off,
no autonomy) with a scripted plan, records the commanded angle and the vehicle's road-wheel angle
and fits the servo model of the NMPC (``nmpc_model.servo_dynamics``): a second-order lag

    delta'' = wn^2 (delta_a - delta) - 2 zeta wn delta'

by least squares on the simulated response. The excitation is NMPC-like: ramps between random
levels at rates up to the 5 deg/s bound, with holds.

    .venv/bin/python -m masc.lab.servo_id            # prints the fit (config/nmpc.yaml)
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from scipy.optimize import least_squares

from masc.runtime.core import Core, Inputs, Output
from masc.runtime.inprocess import InProcessRunner
from schemas import AutonomyPlan, TrialConfig, VehicleState, unstamped

DT_S = 0.01


def ramp_profile(duration_s: float, seed: int, rate_max_radps: float, level_max_rad: float):
    """delta_a(t) at DT_S: ramps between random levels at random rates <= rate_max, with holds."""
    rng = np.random.default_rng(seed)
    n = int(duration_s / DT_S) + 1
    out = np.zeros(n)
    k, d = int(2.0 / DT_S), 0.0  # 2 s at zero while the arbiter engages
    while k < n:
        target = float(rng.uniform(-level_max_rad, level_max_rad))
        rate = float(rng.uniform(0.2, 1.0)) * rate_max_radps
        while k < n and abs(target - d) > 1e-12:
            step = min(abs(target - d), rate * DT_S)
            d += math.copysign(step, target - d)
            out[k] = d
            k += 1
        hold = int(float(rng.uniform(0.0, 1.5)) / DT_S)
        out[k : k + hold] = d
        k += hold
    return out


class ScriptedPlan(Core):
    """Publishes, every 10 ms, a one-second plan holding the scripted delta_a(t) and speed 0."""

    name = "autonomy"
    period_s = DT_S
    inputs = ("vehicle/state",)
    outputs = ("autonomy/plan",)

    def __init__(self, delta: np.ndarray) -> None:
        self.delta = delta
        self.road_wheel: list[float] = []

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        st = inp.latest("vehicle/state")
        self.road_wheel.append(st.road_wheel_angle_rad if isinstance(st, VehicleState) else 0.0)
        k = min(round(t_s / DT_S), len(self.delta) - 1)
        seg = self.delta[k : k + 21]
        seg = np.concatenate([seg, np.full(21 - len(seg), seg[-1])])
        plan = AutonomyPlan(
            header=unstamped(valid=True),
            t0_s=float(t_s),
            dt_s=0.05,
            delta_a_rad=[float(v) for v in seg[::5]],
            speed_mps=[0.0] * 5,
            status="ok",
            solver="servo-id",
            solve_time_ms=0.0,
            iterations=0,
            cost=0.0,
        )
        return [("autonomy/plan", plan)]


def record(delta_a: np.ndarray, track: str = "1") -> tuple[np.ndarray, np.ndarray]:
    """(t, road-wheel angle) of the real arbiter + wheel + vehicle chain under delta_a(t).

    The plan published at tick k is executed by the arbiter from tick k + 1 on at the plan's own
    times (the arbiter samples delta_a at its tick time), so the response is taken in absolute
    time: the vehicle state published at tick k (the plant at t_k) is read at tick k + 1."""
    from services.arbiter.core import ArbiterCore
    from services.driver.core import DriverCore
    from services.vehicle.core import VehicleCore
    from services.wheel_gateway.core import WheelGatewayCore

    cfg = TrialConfig(
        trial_id="servo-id", track=track, driver="hands-off", obstacles=False, autonomy="geometric"
    )
    script = ScriptedPlan(delta_a)
    cores = [VehicleCore(cfg), WheelGatewayCore(cfg), ArbiterCore(cfg), script, DriverCore(cfg)]
    runner = InProcessRunner(cores, cfg.trial_id, DT_S)
    for _ in range(len(delta_a)):
        runner.tick()
    t = DT_S * np.arange(len(delta_a))
    rw = np.asarray(script.road_wheel)
    return t, np.concatenate([rw[1:], rw[-1:]])


def simulate(delta_a: np.ndarray, wn: float, zeta: float, d0: float = 0.0) -> np.ndarray:
    """The servo model at DT_S (exact discretisation of the linear ODE, input held per step)."""
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])
    b = np.array([0.0, wn * wn])
    # zero-order-hold discretisation via the augmented matrix exponential
    from scipy.linalg import expm

    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2] = a, b
    e = expm(m * DT_S)
    ad, bd = e[:2, :2], e[:2, 2]
    x = np.array([d0, 0.0])
    out = np.empty(len(delta_a))
    for k, u in enumerate(delta_a):
        out[k] = x[0]
        x = ad @ x + bd * u
    return out


def fit(delta_a: np.ndarray, rw: np.ndarray, skip_s: float = 2.0) -> dict:
    m = slice(int(skip_s / DT_S), None)

    def res(p):
        return (simulate(delta_a, p[0], p[1]) - rw)[m]

    sol = least_squares(res, x0=[8.0, 0.7], bounds=([0.5, 0.05], [100.0, 5.0]))
    wn, zeta = (float(v) for v in sol.x)
    r = res(sol.x)

    # the best first-order lag delta' = (delta_a - delta) / T, for comparison
    def first_order(tau: float) -> np.ndarray:
        a = math.exp(-DT_S / tau)
        out, x = np.empty(len(delta_a)), 0.0
        for k, u in enumerate(delta_a):
            out[k] = x
            x = a * x + (1.0 - a) * u
        return out

    first = least_squares(lambda p: (first_order(p[0]) - rw)[m], x0=[0.1], bounds=([0.005], [2]))
    return {
        "wn_radps": wn,
        "zeta": zeta,
        "rms_rad": float(np.sqrt(np.mean(r**2))),
        "max_abs_rad": float(np.max(np.abs(r))),
        "signal_rms_rad": float(np.sqrt(np.mean(rw[m] ** 2))),
        "equivalent_lag_s": 2.0 * zeta / wn,
        "first_order_tau_s": float(first.x[0]),
        "first_order_rms_rad": float(np.sqrt(np.mean(first.fun**2))),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=120.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--rate-max-deg-s", type=float, default=5.0)
    ap.add_argument("--level-max-deg", type=float, default=4.0)
    args = ap.parse_args(argv)
    out = {}
    for seed in args.seeds:
        rate, level = math.radians(args.rate_max_deg_s), math.radians(args.level_max_deg)
        da = ramp_profile(args.duration_s, seed, rate, level)
        _, rw = record(da)
        out[f"seed{seed}"] = fit(da, rw)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
