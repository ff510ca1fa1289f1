"""NMPC planner of the autonomy (spec section 3), pure: state in, timestamped plan out.

The optimal control problem, built once and solved often:

* the published 3-DoF model (``nmpc_model``), states ``x, y, psi, v, r, delta, u, a_x``, controls
  ``gamma, J_x``, multiple shooting over ``N`` intervals of a horizon ``T_p`` with RK4 inside each
  interval; time is normalised so that ``T_p`` is a parameter (exp2, exp3-5) or a decision
  variable (exp1) without rebuilding;
* bounds (Eq. 2.3): ``|delta| <= 30 deg``, ``|gamma| <= 5 deg/s``, ``|J_x| <= 5 m/s^3``,
  ``0.01 <= u <= min(29, u_x,max)`` and ``a_x,min(u) <= a_x <= a_x,max(u)`` (cubic fits);
* tracking error ``y_ref - y``: the offset to the *perceived* centre line (the real one shifted by
  ``bias_m``, left +). Each shooting node carries a local reference (point, heading, curvature)
  taken at the station of that node in the warm-start trajectory; the error is the distance to the
  osculating circle there (``nmpc_model.lateral_error``). This keeps the NLP smooth and small (no
  spline of the whole track in the solver) and is re-anchored at every solve;
* costs ``exp1`` (Eq. 3.3), ``exp2`` (Eq. 3.5) and ``exp3-5`` (Eq. 4.1) with the weights of
  ``config/nmpc.yaml``; see ``docs/autonomy_nmpc.md`` for the decisions the text leaves open.

Obstacles are invisible to the planner. Every solve reports status, iterations, solve time and
cost; a plan holding a non-finite value is never returned (status ``failed`` instead).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from services.autonomy.nmpc_model import (
    IAX,
    IDA,
    IDD,
    IDELTA,
    IPSI,
    IU,
    IX,
    IY,
    NU,
    NX,
    ModelFunctions,
    NmpcParams,
    along_error,
    ax_bounds,
    lateral_error,
    load_nmpc_params,
    midpoint_residual,
    poly3,
    soft_load_term,
)
from services.autonomy.planner import PlanRequest, PlanResult
from world.track import Track

NREF = 5  # per-node reference: x_r, y_r, cos psi_r, sin psi_r, kappa_r
BIG = 1.0e20


@dataclass(frozen=True)
class NmpcRequest(PlanRequest):
    """A plan request with the steering servo's state (``nmpc_model.servo_dynamics``).

    ``delta_cmd_rad``: the angle the plan in force commands at ``t_s`` (what the arbiter is
    executing; NaN if none: the measured angle is used); ``delta_rate_radps``: the measured rate
    of the road-wheel angle. A plain ``PlanRequest`` means: command = measured angle, rate 0."""

    delta_cmd_rad: float = math.nan
    delta_rate_radps: float = 0.0


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class Problem:
    """Numeric data of one solve, in a frame translated to the vehicle position."""

    x0: np.ndarray  # (NX,)
    refs: np.ndarray  # (N+1, NREF)
    prog_off_m: float  # station of the terminal reference minus the vehicle's station
    t_p_s: float  # horizon (fixed) or its initial guess (exp1)
    u_ub: np.ndarray  # (N+1,) speed upper bound per node
    u_c_mps: float  # exp2 constant speed
    dist_req_m: float  # exp1 terminal progress
    x_guess: np.ndarray  # (N+1, NX)
    u_guess: np.ndarray  # (N, NU)
    warm: bool
    lam: dict = field(default_factory=dict)  # backend-specific multipliers for a warm start


@dataclass
class SolveOut:
    x: np.ndarray  # (N+1, NX)
    u: np.ndarray  # (N, NU)
    t_p_s: float
    ok: bool
    status: str  # solver's own return status
    iterations: int
    cost: float
    solve_time_ms: float
    lam: dict = field(default_factory=dict)


# --- the OCP as CasADi expressions, shared by the backends -------------------------------------


def stage_cost(x, uc, ref, u_c, p: NmpcParams):
    """Integrand of the chosen cost (per unit time)."""
    e = lateral_error(x, ref)
    soft = soft_load_term(x, p)
    if p.cost == "exp2":  # Eq. 3.5 (+ the documented speed-holding terms)
        w = p.weights.exp2
        return (
            w.w1 * e**2
            + w.w2 * uc[0] ** 2
            + w.w3 * soft
            + w.speed_weight * (x[IU] - u_c) ** 2
            + w.jerk_weight * uc[1] ** 2
        )
    w1 = p.weights.exp1 if p.cost == "exp1" else p.weights.exp3_5  # Eq. 3.3 / Eq. 4.1
    return w1.w2 * e**2 + w1.w3 * uc[0] ** 2 + w1.w4 * uc[1] ** 2 + w1.w5 * soft


def terminal_state_cost(x, ref, u_c, p: NmpcParams):
    """State part of the integrand at the last node (its controls do not exist)."""
    return stage_cost(x, ca.DM.zeros(NU), ref, u_c, p)


def progress_reward(x, ref, prog_off, p: NmpcParams):
    """Eq. 4.1 ``w1 x(t_P)`` read as the prose intends: reward terminal progress along the track.

    Progress = station of the terminal reference - station of the vehicle + along-track offset of
    the terminal state; entering the cost with a minus sign (maximised)."""
    return -p.weights.exp3_5.w1 * (prog_off + along_error(x, ref))


class IpoptBackend:
    """CasADi ``nlpsol`` with IPOPT and MUMPS; SX graph (already expanded), optional JIT."""

    name = "ipopt"

    def __init__(self, p: NmpcParams):
        self.p = p
        hz = p.horizon
        N = hz.n_intervals
        self.N = N
        free_t = p.cost == "exp1"
        self.free_t = free_t
        X = ca.SX.sym("X", NX, N + 1)
        U = ca.SX.sym("U", NU, N)
        T = ca.SX.sym("T")  # the free final time (exp1 only; unused otherwise)
        R = ca.SX.sym("R", NREF, N + 1)
        Tpar = ca.SX.sym("Tpar")
        prog_off = ca.SX.sym("prog_off")
        u_c = ca.SX.sym("u_c")
        dist_req = ca.SX.sym("dist_req")
        Tp = T if free_t else Tpar
        h = Tp / N
        lim = p.limits
        J = 0
        gaps, g_up, g_lo = [], [], []
        for k in range(N):
            xk, uk = X[:, k], U[:, k]
            J = J + h * stage_cost(xk, uk, R[:, k], u_c, p)
            gaps.append(midpoint_residual(xk, X[:, k + 1], uk, h, p))
            xn = X[:, k + 1]
            g_up.append(xn[IAX] - poly3(lim.ax_max_coef, xn[IU]))
            g_lo.append(xn[IAX] - poly3(lim.ax_min_coef, xn[IU]))
        J = J + h * terminal_state_cost(X[:, N], R[:, N], u_c, p)
        g = [ca.vertcat(*gaps), ca.vertcat(*g_up), ca.vertcat(*g_lo)]
        lbg = [np.zeros(NX * N), -BIG * np.ones(N), np.zeros(N)]
        ubg = [np.zeros(NX * N), np.zeros(N), BIG * np.ones(N)]
        if free_t:  # Eq. 3.3: minimum time to travel the horizon distance
            J = J + p.weights.exp1.w1 * T
            g.append(prog_off + along_error(X[:, N], R[:, N]) - dist_req)
            lbg.append(np.zeros(1))
            ubg.append(BIG * np.ones(1))
        elif p.cost == "exp3-5":
            J = J + progress_reward(X[:, N], R[:, N], prog_off, p)
        w = [ca.vec(X), ca.vec(U)] + ([T] if free_t else [])
        self.nw = NX * (N + 1) + NU * N + (1 if free_t else 0)
        nlp = {
            "x": ca.vertcat(*w),
            "f": J,
            "g": ca.vertcat(*g),
            "p": ca.vertcat(ca.vec(R), Tpar, prog_off, u_c, dist_req),
        }
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        ip = p.ipopt
        base: dict[str, Any] = {
            "print_time": False,
            "expand": True,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.linear_solver": "mumps",
            "ipopt.max_iter": ip.max_iter,
            "ipopt.tol": ip.tol,
            "ipopt.acceptable_tol": ip.acceptable_tol,
            "ipopt.max_wall_time": p.timeout_s,
        }
        if ip.jit:
            base.update(
                {"jit": True, "compiler": "shell", "jit_options": {"flags": [ip.jit_flags]}}
            )
        warm = dict(base)
        warm.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": ip.mu_init_warm,
                "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_slack_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6,
            }
        )
        try:
            self.cold = ca.nlpsol("nmpc_cold", "ipopt", nlp, base)
        except RuntimeError as exc:
            raise_if_plugin_missing(exc)
            raise
        self.warm = (
            ca.nlpsol("nmpc_warm", "ipopt", nlp, warm) if ip.warm_start_multipliers else None
        )

    def shift_multipliers(self, lam: dict, shift: int) -> dict:
        """Shift each per-node block of the multipliers by `shift` nodes (hold the last)."""
        N = self.N

        def sh(v: np.ndarray, width: int) -> np.ndarray:
            if shift <= 0:
                return v
            blocks = v.reshape(-1, width)
            m = min(shift, len(blocks) - 1)
            return np.concatenate([blocks[m:], np.repeat(blocks[-1:], m, axis=0)]).ravel()

        lx, lg = lam["lam_x"], lam["lam_g"]
        nx_, nu_ = NX * (N + 1), NU * N
        parts_x = [sh(lx[:nx_], NX), sh(lx[nx_ : nx_ + nu_], NU), lx[nx_ + nu_ :]]
        ng = NX * N
        parts_g = [
            sh(lg[:ng], NX),
            sh(lg[ng : ng + N], 1),
            sh(lg[ng + N : ng + 2 * N], 1),
            lg[ng + 2 * N :],
        ]
        out_x = np.concatenate(parts_x)
        out_x[:NX] = 0.0  # the initial state is fixed anew
        return {"lam_x": out_x, "lam_g": np.concatenate(parts_g)}

    def _bounds(self, prob: Problem) -> tuple[np.ndarray, np.ndarray]:
        N, lim, hz = self.N, self.p.limits, self.p.horizon
        lbx = -BIG * np.ones((N + 1, NX))
        ubx = BIG * np.ones((N + 1, NX))
        lbx[:, IDA], ubx[:, IDA] = -lim.delta_max_rad, lim.delta_max_rad  # the commanded angle
        lbx[:, IU], ubx[:, IU] = lim.u_min_mps, prob.u_ub
        lbx[0], ubx[0] = prob.x0, prob.x0
        lbu = np.tile([-lim.gamma_max_radps, -lim.jerk_max_mps3], (N, 1))
        ubu = -lbu
        lb = [lbx.ravel(), lbu.ravel()]
        ub = [ubx.ravel(), ubu.ravel()]
        if self.free_t:
            lb.append(np.array([hz.t_min_s]))
            ub.append(np.array([hz.t_max_s]))
        return np.concatenate(lb), np.concatenate(ub)

    def solve(self, prob: Problem) -> SolveOut:
        N = self.N
        lbx, ubx = self._bounds(prob)
        w0 = [prob.x_guess.ravel(), prob.u_guess.ravel()]
        if self.free_t:
            w0.append(np.array([prob.t_p_s]))
        w0 = np.clip(np.concatenate(w0), lbx, ubx)
        par = np.concatenate(
            [prob.refs.ravel(), [prob.t_p_s, prob.prog_off_m, prob.u_c_mps, prob.dist_req_m]]
        )
        args = {"x0": w0, "p": par, "lbx": lbx, "ubx": ubx, "lbg": self.lbg, "ubg": self.ubg}
        solver = self.cold
        if prob.warm and self.warm is not None and "lam_x" in prob.lam:
            solver = self.warm
            args["lam_x0"] = prob.lam["lam_x"]
            args["lam_g0"] = prob.lam["lam_g"]
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN in the model)
            dt = (time.perf_counter() - t0) * 1e3
            return SolveOut(
                prob.x_guess, prob.u_guess, prob.t_p_s, False, str(exc)[:60], 0, math.nan, dt
            )
        dt = (time.perf_counter() - t0) * 1e3
        wopt = np.asarray(sol["x"]).ravel()
        xs = wopt[: NX * (N + 1)].reshape(N + 1, NX)
        us = wopt[NX * (N + 1) : NX * (N + 1) + NU * N].reshape(N, NU)
        tp = float(wopt[-1]) if self.free_t else prob.t_p_s
        status = str(stats.get("return_status", "unknown"))
        ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        return SolveOut(
            xs,
            us,
            tp,
            ok,
            status,
            int(stats.get("iter_count", 0)),
            float(sol["f"]),
            dt,
            {"lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel()},
        )


def raise_if_plugin_missing(exc: RuntimeError) -> None:
    """CasADi's "Plugin 'ipopt' is not found" (the plugin library did not load) as the
    self-check's message: which package is broken and the fix (services/autonomy/selfcheck.py)."""
    text = str(exc)
    if "Plugin 'ipopt'" in text or "libcasadi_nlpsol_ipopt" in text:
        from services.autonomy.selfcheck import ipopt_broken_message, short

        raise RuntimeError(ipopt_broken_message(short(exc))) from exc


def make_backend(p: NmpcParams):
    if p.backend == "acados":
        try:
            from services.autonomy.nmpc_acados import AcadosBackend, _acados_env

            _acados_env()  # the package and its libraries load (the same message as the doctor)
        except (ImportError, OSError) as exc:
            from services.autonomy.selfcheck import acados_load_message

            raise RuntimeError(acados_load_message(exc)) from exc
        return AcadosBackend(p)
    return IpoptBackend(p)


class NmpcPlanner:
    """``plan(req) -> PlanResult``: one receding-horizon solve from the measured state.

    Constructed with the perceived track: the real centre line offset by ``bias_m`` (left +).
    Keeps its last solution (in track coordinates) to warm-start the next solve from it, shifted
    to the new request time. ``warm_start=False`` makes every solve cold (for comparisons).
    """

    def __init__(
        self,
        track: Track,
        bias_m: float = 0.0,
        params: NmpcParams | None = None,
        *,
        backend: str | None = None,
        cost: str | None = None,
        warm_start: bool = True,
    ):
        p = params if params is not None else load_nmpc_params()
        upd = {}
        if backend is not None:
            upd["backend"] = backend
        if cost is not None:
            upd["cost"] = cost
        if upd:
            p = NmpcParams.model_validate({**p.model_dump(by_alias=True), **upd})
        self.p = p
        self.track = track
        self.bias_m = float(bias_m)
        self.warm_start = warm_start
        self.N = p.horizon.n_intervals
        self.backend = make_backend(p)
        self.model = ModelFunctions(p)
        self._last: dict | None = None  # t0, h, X (track frame), U, lam
        self.last_solve: SolveOut | None = None

    @property
    def solver_name(self) -> str:
        return self.backend.name

    def reset(self) -> None:
        self._last = None

    # --- reference -----------------------------------------------------------------------------
    def _refs_at(self, stations: np.ndarray) -> np.ndarray:
        """The reference of each station, rows (N+1, NREF): the perceived line, i.e. the centre
        line offset by the bias (x, y, cos psi, sin psi, its curvature kappa / (1 - b kappa)),
        interpolated at all of them in one call per quantity (np.interp gives each element as
        its scalar call, ``Track.at``)."""
        tr = self.track
        sc = np.clip(np.asarray(stations, dtype=float), 0.0, tr.length_m)
        b = self.bias_m
        out = np.empty((len(sc), NREF))
        cols = (np.interp(sc, tr.s, q).tolist() for q in (tr.x, tr.y, tr.psi, tr.kappa))
        for k, (x, y, psi, kappa) in enumerate(zip(*cols, strict=True)):
            den = 1.0 - b * kappa
            out[k] = (
                x - b * math.sin(psi),
                y + b * math.cos(psi),
                math.cos(psi),
                math.sin(psi),
                kappa / den if den > 0.1 else 0.0,
            )
        return out

    def _stations(self, xy: np.ndarray, s0: float) -> np.ndarray:
        out = np.empty(len(xy))
        hint = s0
        for k, (x, y) in enumerate(xy):
            hint = self.track.project(float(x), float(y), hint)[0]
            out[k] = hint
        return np.maximum.accumulate(out)  # stations along the horizon never run backwards

    # --- speed envelope ------------------------------------------------------------------------
    def _speed_ub(self, x0: np.ndarray, t: np.ndarray, limit: float) -> np.ndarray:
        """Per-node speed bound: the limit, relaxed where the vehicle cannot yet be below it
        (hardest braking from the current state under the jerk and a_x,min bounds)."""
        lim = self.p.limits
        cap = min(limit, lim.u_max_mps)
        u, a = float(x0[IU]), float(x0[IAX])
        env = np.full(len(t), -math.inf)
        tt, j = 0.0, 0
        dt = 0.01
        # braking at the jerk bound also covers the overshoot of a still-positive a_x
        while j < len(t) and not (u <= cap - 0.2 and a <= 0.0):
            if tt >= t[j] - 1e-12:
                env[j] = u
                j += 1
                continue
            amin = ax_bounds(u, self.p)[0]
            a = max(a - lim.jerk_max_mps3 * dt, amin)
            u = max(u + a * dt, lim.u_min_mps)
            tt += dt
        # (not clipped at u_max: a state at u_max with a_x > 0 overshoots it unavoidably)
        return np.maximum(max(cap, lim.u_min_mps), env + 0.1)

    # --- horizon -------------------------------------------------------------------------------
    def _horizon(self, u0: float) -> float:
        hz = self.p.horizon
        if hz.mode == "time":
            return hz.time_s
        t = hz.distance_m / max(u0, hz.speed_floor_mps)
        return min(max(t, hz.t_min_s), hz.t_max_s)

    # --- warm start ----------------------------------------------------------------------------
    def _guess(self, t_s: float, x0: np.ndarray, t_p: float, s0: float):
        N = self.N
        h = t_p / N
        tk = t_s + h * np.arange(N + 1)
        last = self._last if self.warm_start else None
        if last is not None and tk[0] < last["t0"] + last["h"] * N:
            tprev = last["t0"] + last["h"] * np.arange(N + 1)
            X = np.column_stack([np.interp(tk, tprev, last["X"][:, i]) for i in range(NX)])
            idx = np.clip(np.floor((tk[:-1] - last["t0"]) / last["h"]).astype(int), 0, N - 1)
            U = last["U"][idx].copy()
            # beyond the previous horizon: propagate with zero steering rate and jerk
            for k in range(1, N + 1):
                if tk[k] > tprev[-1]:
                    U[k - 1] = 0.0
                    X[k] = self.model.integrate(X[k - 1], U[k - 1], h)
            X[0] = x0
            return X, U, True, round((t_s - last["t0"]) / last["h"])
        return self._guess_cold(t_s, x0, t_p, s0)

    def _guess_cold(self, t_s: float, x0: np.ndarray, t_p: float, s0: float):
        N = self.N
        h = t_p / N
        tk = t_s + h * np.arange(N + 1)
        # cold: along the perceived line at the current speed, steering for its curvature
        u = max(float(x0[IU]), 1.0)
        X = np.tile(x0, (N + 1, 1))
        L = self.p.vehicle.la_m + self.p.vehicle.lb_m
        refs = self._refs_at(s0 + u * (tk - t_s))
        for k in range(1, N + 1):
            ref = refs[k]
            X[k, IX], X[k, IY] = ref[0], ref[1]
            X[k, IPSI] = x0[IPSI] + wrap_angle(math.atan2(ref[3], ref[2]) - x0[IPSI])
            X[k, IDELTA] = X[k, IDA] = float(np.clip(L * ref[4], -0.5, 0.5))
            X[k, 3:5] = 0.0
            X[k, IAX] = 0.0
            X[k, IDD] = 0.0
        return X, np.zeros((N, NU)), False, 0

    # --- plan ----------------------------------------------------------------------------------
    def plan(self, req: PlanRequest) -> PlanResult:
        try:
            vals = [req.t_s, req.x_m, req.y_m, req.yaw_rad, req.u_mps, req.v_mps, req.r_radps]
            vals += [req.ax_mps2, req.delta_rad, req.s_m, req.speed_max_mps]
            if not all(math.isfinite(float(v)) for v in vals):
                raise ValueError("non-finite request")
            return self._plan(req)
        except (ValueError, RuntimeError, FloatingPointError) as exc:
            self.last_solve = None
            return self._failed(req, f"error: {exc}"[:32], 0.0, 0)

    def _failed(self, req: PlanRequest, why: str, ms: float, it: int) -> PlanResult:
        lim = self.p.limits
        d = (
            float(np.clip(req.delta_rad, -lim.delta_max_rad, lim.delta_max_rad))
            if math.isfinite(req.delta_rad)
            else 0.0
        )
        cmd = getattr(req, "delta_cmd_rad", math.nan)
        if math.isfinite(cmd):  # hold the command in force rather than jump to the measured angle
            d = float(np.clip(cmd, -lim.delta_max_rad, lim.delta_max_rad))
        u = float(np.clip(req.u_mps, 0.0, lim.u_max_mps)) if math.isfinite(req.u_mps) else 0.0
        return PlanResult(
            req.t_s if math.isfinite(req.t_s) else 0.0,
            self.p.plan_dt_s,
            np.array([d]),
            np.array([u]),
            "failed",
            self.solver_name,
            ms if math.isfinite(ms) else 0.0,
            it,
            math.nan,
        )

    def _plan(self, req: PlanRequest) -> PlanResult:
        p, N, lim = self.p, self.N, self.p.limits
        s0, _, psi_tr = self.track.project(req.x_m, req.y_m, req.s_m)
        u0 = float(np.clip(req.u_mps, lim.u_min_mps, lim.u_max_mps))
        lo, hi = ax_bounds(u0, p)
        delta = float(np.clip(req.delta_rad, -lim.delta_max_rad, lim.delta_max_rad))
        # Servo state: the command in force (continuity of the executed plan) and the measured
        # rate; without a servo model the tyres see the command, so both are the measured angle.
        cmd = getattr(req, "delta_cmd_rad", math.nan)
        rate = getattr(req, "delta_rate_radps", 0.0)
        if p.servo.model == "none" or not math.isfinite(cmd):
            cmd = delta
        if p.servo.model == "none" or not math.isfinite(rate):
            rate = 0.0
        x0 = np.array(
            [
                req.x_m,
                req.y_m,
                psi_tr + wrap_angle(req.yaw_rad - psi_tr),  # continuous with the track heading
                req.v_mps,
                req.r_radps,
                delta,
                u0,
                float(np.clip(req.ax_mps2, lo, hi)),
                float(np.clip(cmd, -lim.delta_max_rad, lim.delta_max_rad)),
                float(rate),
            ]
        )
        t_p = self._horizon(u0)
        X, U, warm, shift = self._guess(req.t_s, x0, t_p, s0)
        if warm and p.cost == "exp1" and self._last is not None:
            t_p = float(np.clip(self._last["tp"], p.horizon.t_min_s, p.horizon.t_max_s))
            X, U, warm, shift = self._guess(req.t_s, x0, t_p, s0)
        stations = self._stations(X[:, :2], s0)
        refs = self._refs_at(stations)
        h = t_p / N
        u_ub = self._speed_ub(x0, h * np.arange(N + 1), req.speed_max_mps)
        # exp1 needs the horizon distance to be reachable within t_max under the bound
        dist_req = min(p.horizon.distance_m, 0.9 * float(np.max(u_ub)) * p.horizon.t_max_s)
        # local frame: translate positions so the vehicle is at the origin (scaling)
        ox, oy = x0[IX], x0[IY]
        x0l = x0.copy()
        x0l[IX] -= ox
        x0l[IY] -= oy
        Xl = X.copy()
        Xl[:, IX] -= ox
        Xl[:, IY] -= oy
        refl = refs.copy()
        refl[:, 0] -= ox
        refl[:, 1] -= oy
        lam = {}
        if warm and self._last is not None and self._last.get("lam"):
            lam = (
                self.backend.shift_multipliers(self._last["lam"], shift)
                if hasattr(self.backend, "shift_multipliers")
                else self._last["lam"]
            )
        prob = Problem(
            x0=x0l,
            refs=refl,
            prog_off_m=float(stations[-1] - s0),
            t_p_s=t_p,
            u_ub=u_ub,
            u_c_mps=min(p.weights.exp2.speed_mps, float(req.speed_max_mps)),
            dist_req_m=dist_req,
            x_guess=Xl,
            u_guess=U,
            warm=warm,
            lam=lam,
        )
        out = self.backend.solve(prob)
        if warm and not out.ok and out.solve_time_ms < 0.5e3 * p.timeout_s:
            # a warm start can mislead the solver after a large change: one cold retry
            Xc, Uc, _, _ = self._guess_cold(req.t_s, x0, t_p, s0)
            Xc[:, IX] -= ox
            Xc[:, IY] -= oy
            spent = out.solve_time_ms
            prob = replace(prob, x_guess=Xc, u_guess=Uc, warm=False, lam={})
            out = self.backend.solve(prob)
            out.solve_time_ms += spent
        for _ in range(p.horizon.refine_max):
            # Re-anchor the node references where the solution ran far along the track from
            # the guess they were taken from (cold starts, large speed changes), and re-solve.
            if not out.ok or not np.all(np.isfinite(out.x)):
                break
            c, sn = prob.refs[:, 2], prob.refs[:, 3]
            along = c * (out.x[:, IX] - prob.refs[:, 0]) + sn * (out.x[:, IY] - prob.refs[:, 1])
            if float(np.max(np.abs(along))) <= p.horizon.refine_along_m:
                break
            Xs = out.x.copy()
            Xs[:, IX] += ox
            Xs[:, IY] += oy
            st2 = self._stations(Xs[:, :2], s0)
            ref2 = self._refs_at(st2)
            ref2[:, 0] -= ox
            ref2[:, 1] -= oy
            prev = out
            prob = replace(
                prob,
                refs=ref2,
                prog_off_m=float(st2[-1] - s0),
                t_p_s=out.t_p_s,
                x_guess=out.x,
                u_guess=out.u,
                warm=True,
                lam=out.lam,
            )
            out = self.backend.solve(prob)
            out.solve_time_ms += prev.solve_time_ms
            out.iterations += prev.iterations
        self.last_solve = out
        finite = bool(
            np.all(np.isfinite(out.x)) and np.all(np.isfinite(out.u)) and math.isfinite(out.cost)
        )
        if not (out.ok and finite and math.isfinite(out.t_p_s) and out.t_p_s > 0):
            if not finite:
                self._last = None  # never warm-start from garbage
            return self._failed(req, out.status, out.solve_time_ms, out.iterations)
        Xg = out.x.copy()
        Xg[:, IX] += ox
        Xg[:, IY] += oy
        self._last = {
            "t0": req.t_s,
            "h": out.t_p_s / N,
            "X": Xg,
            "U": out.u,
            "lam": out.lam,
            "tp": out.t_p_s,
        }
        return self._result(req.t_s, out)

    def _result(self, t0: float, out: SolveOut) -> PlanResult:
        p, N, lim = self.p, self.N, self.p.limits
        h = out.t_p_s / N
        tn = h * np.arange(N + 1)
        n = math.floor(out.t_p_s / p.plan_dt_s + 1e-9) + 1
        tq = p.plan_dt_s * np.arange(n)
        # the published angle is the command delta_a (the servo turns it into the tyres' angle)
        delta = np.clip(np.interp(tq, tn, out.x[:, IDA]), -lim.delta_max_rad, lim.delta_max_rad)
        speed = np.clip(np.interp(tq, tn, out.x[:, IU]), 0.0, lim.u_max_mps)
        return PlanResult(
            t0,
            p.plan_dt_s,
            delta,
            speed,
            "ok",
            self.solver_name,
            out.solve_time_ms,
            out.iterations,
            float(out.cost),
        )

    def predicted(self) -> dict | None:
        """The last solution (track frame): t0, node spacing h, states X (N+1, 8), controls U."""
        return None if self._last is None else dict(self._last)
