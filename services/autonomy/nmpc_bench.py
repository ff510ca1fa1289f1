"""Benchmark and closed-loop check of the NMPC with its own model as the plant.

``bench_nmpc(backend, solves=200, track="1")`` runs consecutive receding-horizon solves along a
track and returns solve-time and iteration figures; ``closed_loop(...)`` drives a whole track
hands-off and returns the lane-keeping error and the lowest rear tyre load. Both step the plant
(the published 3-DoF model, RK4 at 10 ms) and the executor in one process, deterministically.

    python -m services.autonomy.nmpc_bench bench --backend ipopt --solves 200
    python -m services.autonomy.nmpc_bench closed-loop --track 1 --speed 12.5
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from services.autonomy.nmpc import NmpcPlanner, NmpcRequest, wrap_angle
from services.autonomy.nmpc_model import (
    IAX,
    IDA,
    IDD,
    IDELTA,
    IPSI,
    IR,
    IU,
    IV,
    IX,
    IY,
    NU,
    NX,
    ModelFunctions,
    NmpcParams,
    ax_bounds,
    load_nmpc_params,
    poly3,
    rk4,
)
from services.autonomy.planner import PlanResult
from services.autonomy.receding import RecedingHorizon
from world.track import Track, load_track


@dataclass
class Plant:
    """The NMPC's own model driven by a plan: the commanded angle follows delta_a(t) at the
    steering-rate bound (the model's servo turns it into the road-wheel angle), the speed follows
    u(t) through a jerk-limited acceleration servo (the proportional gain 1/speed_tau_s is the
    vehicle's speed controller's, config/vehicle.yaml speed_control.kp_per_s)."""

    p: NmpcParams
    dt_s: float = 0.01
    speed_tau_s: float = 1.0

    def __post_init__(self) -> None:
        self.f = ModelFunctions(self.p, steps=1)
        self._runs: dict[int, ca.Function] = {}  # predict's n steps, by n

    def step(self, x: np.ndarray, plan: PlanResult, t_s: float) -> np.ndarray:
        lim = self.p.limits
        d_next, u_next = plan.sample(t_s + self.dt_s)
        _, u_now = plan.sample(t_s)
        gamma = float(
            np.clip((d_next - x[IDA]) / self.dt_s, -lim.gamma_max_radps, lim.gamma_max_radps)
        )
        # speed: the plan's own acceleration plus a slow correction of the speed error
        lo, hi = ax_bounds(float(x[IU]), self.p)
        a_ff = (u_next - u_now) / self.dt_s
        a_des = float(np.clip(a_ff + (u_now - x[IU]) / self.speed_tau_s, lo, hi))
        jerk = float(np.clip((a_des - x[IAX]) / 0.1, -lim.jerk_max_mps3, lim.jerk_max_mps3))
        xn = self.f.integrate(x, np.array([gamma, jerk]), self.dt_s)
        xn[IU] = max(xn[IU], lim.u_min_mps)
        return xn

    def predict(
        self, x: np.ndarray, plan: PlanResult, t_s: float, n: int
    ) -> tuple[np.ndarray, float]:
        """``n`` steps from ``t_s``: the state and time after them, as ``n`` calls of ``step``
        give them (the same operations, evaluated by CasADi in one call instead of ``n``)."""
        ts = [t_s]
        for _ in range(n):
            ts.append(ts[-1] + self.dt_s)  # the time accumulated as the stepping loop does
        if n == 0:
            return x, t_s
        d, u = plan.samples(np.array(ts))
        run = self._runs.get(n)
        if run is None:
            run = self._runs[n] = self._step_function().mapaccum("predict", n)
        h = np.full(n, self.dt_s)
        xs = run(x, d[1:], u[:-1], u[1:], h)
        return np.asarray(xs)[:, -1].copy(), ts[-1]

    def _step_function(self) -> ca.Function:
        """``step`` as one CasADi function of (x, delta_a(t + dt), u(t), u(t + dt), dt): the
        servo laws (np.clip as fmin/fmax, which agree on every finite value) and the RK4 step
        of ``ModelFunctions(p, steps=1)``."""
        lim = self.p.limits
        x = ca.SX.sym("x", NX)
        d_next, u_now, u_next, h = (ca.SX.sym(n) for n in ("d_next", "u_now", "u_next", "h"))

        def clip(v, lo, hi):
            return ca.fmin(ca.fmax(v, lo), hi)

        gamma = clip((d_next - x[IDA]) / h, -lim.gamma_max_radps, lim.gamma_max_radps)
        lo, hi = poly3(lim.ax_min_coef, x[IU]), poly3(lim.ax_max_coef, x[IU])
        a_des = clip((u_next - u_now) / h + (u_now - x[IU]) / self.speed_tau_s, lo, hi)
        jerk = clip((a_des - x[IAX]) / 0.1, -lim.jerk_max_mps3, lim.jerk_max_mps3)
        uc = ca.vertcat(gamma, jerk)
        assert uc.shape[0] == NU
        xn = rk4(x, uc, h, self.p, 1)
        xn[IU] = ca.fmax(xn[IU], lim.u_min_mps)
        return ca.Function("plant_step", [x, d_next, u_now, u_next, h], [xn])


def request(t_s: float, x: np.ndarray, s_m: float, speed_max: float) -> NmpcRequest:
    """The request of a model state: measured angle, the command in force and the servo rate."""
    return NmpcRequest(
        t_s=t_s,
        x_m=float(x[IX]),
        y_m=float(x[IY]),
        yaw_rad=wrap_angle(float(x[IPSI])),
        u_mps=float(x[IU]),
        v_mps=float(x[IV]),
        r_radps=float(x[IR]),
        ax_mps2=float(x[IAX]),
        delta_rad=float(x[IDELTA]),
        s_m=s_m,
        speed_max_mps=speed_max,
        delta_cmd_rad=float(x[IDA]),
        delta_rate_radps=float(x[IDD]),
    )


def _start_state(track: Track, s0: float, u0: float) -> np.ndarray:
    x, y, psi, _ = track.at(s0)
    st = np.zeros(NX)
    st[IX], st[IY], st[IPSI], st[IU] = x, y, psi, u0
    return st


def closed_loop(
    track: str | Track = "1",
    speed_max_mps: float = 12.5,
    bias_m: float = 0.0,
    *,
    backend: str | None = None,
    cost: str | None = None,
    params: NmpcParams | None = None,
    s_start_m: float = 0.0,
    s_end_m: float | None = None,
    u_start_mps: float | None = None,
    max_time_s: float = 400.0,
    planner: NmpcPlanner | None = None,
) -> dict:
    """Hands-off run of planner + executor + plant from s_start to s_end (default: the end)."""
    p = params if params is not None else load_nmpc_params()
    tr = load_track(track, obstacles=False) if isinstance(track, str) else track
    pl = planner if planner is not None else NmpcPlanner(tr, bias_m, p, backend=backend, cost=cost)
    rh = RecedingHorizon(pl, nmpc_params=pl.p)
    plant = Plant(pl.p)
    s_end = tr.length_m - 5.0 if s_end_m is None else s_end_m
    x = _start_state(tr, s_start_m, u_start_mps if u_start_mps is not None else p.limits.u_min_mps)
    s, t = s_start_m, 0.0
    lat_c: list[float] = []
    min_load = math.inf
    times: list[float] = []
    iters: list[int] = []
    statuses: dict[str, int] = {}
    speeds = []
    while s < s_end and t < max_time_s:
        out = rh.tick(t, request(t, x, s, speed_max_mps))
        if out is not None:
            statuses[out.status] = statuses.get(out.status, 0) + 1
            if out.status == "ok":
                times.append(out.solve_time_ms)
                iters.append(out.iterations)
        plan = rh.current(t)
        # 10 plant steps per executor tick (100 ms), as a 10 Hz core would run
        for _ in range(10):
            if plan is not None:
                x = plant.step(x, plan, t)
            t += plant.dt_s
            s, lat, _ = tr.project(float(x[IX]), float(x[IY]), s)
            lat_c.append(lat)
            speeds.append(float(x[IU]))
            rl, rr = plant.f.rear_loads(x)
            min_load = min(min_load, rl, rr)
        if not np.all(np.isfinite(x)):
            break
    lats = np.asarray(lat_c)
    sp = np.asarray(speeds)
    settled = sp > 0.9 * min(speed_max_mps, p.limits.u_max_mps)  # lane keeping at speed
    err = np.abs(lats - bias_m)
    return {
        "track": tr.name,
        "speed_max_mps": speed_max_mps,
        "bias_m": bias_m,
        "completed": bool(s >= s_end),
        "time_s": t,
        "mean_abs_err_m": float(np.mean(err)),
        "mean_abs_err_at_speed_m": float(np.mean(err[settled])) if settled.any() else math.nan,
        "max_abs_err_m": float(np.max(err)),
        "mean_offset_m": float(np.mean(lats)),
        "min_rear_load_n": float(min_load),
        "lift_off": bool(min_load <= 0.0),
        "max_speed_mps": float(np.max(sp)),
        "solves": len(times),
        "solve_median_ms": float(np.median(times)) if times else math.nan,
        "solve_max_ms": float(np.max(times)) if times else math.nan,
        "iter_median": float(np.median(iters)) if iters else math.nan,
        "statuses": statuses,
    }


def bench_nmpc(
    backend: str,
    solves: int = 200,
    track: str = "1",
    *,
    speed_max_mps: float = 22.5,
    period_s: float = 0.1,
    cost: str | None = None,
    params: NmpcParams | None = None,
) -> dict:
    """Consecutive receding-horizon solves along a track with the plan's own model as plant.

    Each solve starts from the plant state, the plan is applied at once and the plant runs for
    ``period_s`` before the next solve. The run starts at 10 m/s on the start straight and drives
    into the curves at the speed limit. Returns median / p95 / max of the solve time (wall clock,
    as the solver reports it, and process CPU time) and of the iterations."""
    p = params if params is not None else load_nmpc_params()
    tr = load_track(track, obstacles=False)
    t_build = time.perf_counter()
    pl = NmpcPlanner(tr, 0.0, p, backend=backend, cost=cost)
    build_s = time.perf_counter() - t_build
    plant = Plant(pl.p)
    x = _start_state(tr, 20.0, 10.0)
    s, t = 20.0, 0.0
    wall, cpu, iters, fails = [], [], [], 0
    lat_c = []
    nsteps = max(1, round(period_s / plant.dt_s))
    plan: PlanResult | None = None
    for _ in range(solves):
        if s > tr.length_m - 120.0:  # restart near the finish: stay on the track
            pl.reset()
            x = _start_state(tr, 20.0, 10.0)
            s = 20.0
        req = request(t, x, s, speed_max_mps)
        c0 = time.process_time()
        res = pl.plan(req)
        cpu.append((time.process_time() - c0) * 1e3)
        wall.append(res.solve_time_ms)
        iters.append(res.iterations)
        if res.status == "ok":
            plan = res
        else:
            fails += 1
        for _ in range(nsteps):
            if plan is not None:
                x = plant.step(x, plan, t)
            t += plant.dt_s
        s, lat, _ = tr.project(float(x[IX]), float(x[IY]), s)
        lat_c.append(abs(lat))

    def fig(v: Sequence[float]) -> dict:
        a = np.asarray(v, dtype=float)
        return {
            "median": float(np.median(a)),
            "p95": float(np.percentile(a, 95)),
            "max": float(np.max(a)),
        }

    return {
        "backend": pl.solver_name,
        "cost": pl.p.cost,
        "track": tr.name,
        "solves": solves,
        "failures": fails,
        "build_s": build_s,
        "solve_time_ms": fig(wall),
        "cpu_time_ms": fig(cpu),
        "iterations": fig(iters),
        "mean_abs_lateral_error_m": float(np.mean(lat_c)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="nmpc_bench", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("bench", help="solve-time benchmark")
    b.add_argument("--backend", choices=("ipopt", "acados"), default="ipopt")
    b.add_argument("--solves", type=int, default=200)
    b.add_argument("--track", default="1")
    b.add_argument("--cost", choices=("exp1", "exp2", "exp3-5"), default=None)
    b.add_argument("--json", action="store_true")
    c = sub.add_parser("closed-loop", help="hands-off run of a whole track")
    c.add_argument("--backend", choices=("ipopt", "acados"), default="ipopt")
    c.add_argument("--track", default="1")
    c.add_argument("--speed", type=float, default=12.5)
    c.add_argument("--bias", type=float, default=0.0)
    c.add_argument("--cost", choices=("exp1", "exp2", "exp3-5"), default=None)
    args = ap.parse_args(argv)
    if args.cmd == "bench":
        out = bench_nmpc(args.backend, args.solves, args.track, cost=args.cost)
    else:
        out = closed_loop(args.track, args.speed, args.bias, backend=args.backend, cost=args.cost)
    if getattr(args, "json", False):
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
