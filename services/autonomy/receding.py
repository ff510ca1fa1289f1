"""Receding-horizon executor of the dissertation, as a pure class.

The planner solves while the current plan executes. Of each solution the first
``control_horizon_s`` (3 s) are kept as the executable buffer; a new plan replaces it as soon as
it is available. Replanning runs as fast as possible (``replan_period_s: 0``) or on a fixed period
(e.g. 0.22 s, the dissertation's median solve time).

Latency, two modes:

* ``emulated`` (deterministic, for lockstep and in-process runs): a solve started at ``t`` is
  computed at once but becomes available only at ``t + latency``, the latency being fixed, drawn
  from recorded samples (seeded) or the solve's own measured time;
* ``threaded`` (real time): the solve runs in a worker thread and is applied at the first tick
  after it finishes. Time still comes only from ``t_s``.

Failures: a failed solve, a non-finite plan or a solve not back within ``timeout_s`` leaves the
buffered plan in force (status ``buffered``); once the buffer is exhausted a safe-stop plan takes
over (decelerate at ``safe_stop_ax_mps2``, never below ``a_x,min(u)`` and ramped at the jerk
bound, holding the last planned steering angle), status ``safe-stop``, until a solve succeeds.
Before the first plan nothing is published; if the very first solve fails, the safe stop starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from services.autonomy.nmpc_model import NmpcParams, RecedingParams, ax_bounds, load_nmpc_params
from services.autonomy.planner import Planner, PlanRequest, PlanResult


@dataclass
class _Pending:
    t_start_s: float
    req: PlanRequest
    ready_s: float = math.inf  # emulated: when the result becomes available
    result: PlanResult | None = None  # emulated: computed at once, held until ready_s
    future: Future | None = None  # threaded


class RecedingHorizon:
    """``tick(t_s, req) -> PlanResult | None`` (a plan to publish) and ``current(t_s)``."""

    def __init__(
        self,
        planner: Planner,
        params: RecedingParams | None = None,
        nmpc_params: NmpcParams | None = None,
    ):
        self.np_ = nmpc_params if nmpc_params is not None else load_nmpc_params()
        self.p = params if params is not None else self.np_.receding
        self.planner = planner
        self._rng = np.random.default_rng(self.p.latency_seed)
        self._pool: ThreadPoolExecutor | None = None
        self._pending: _Pending | None = None
        self._abandoned: Future | None = None  # a timed-out threaded solve still running
        self._plan: PlanResult | None = None  # the plan in force (buffer or safe stop)
        self._last_start_s = -math.inf
        self.stats = {"solves": 0, "ok": 0, "failed": 0, "timeouts": 0, "safe_stops": 0}
        self.latencies_s: list[float] = []

    # --- public --------------------------------------------------------------------------------
    def tick(
        self,
        t_s: float,
        req: PlanRequest,
        prepare: Callable[[PlanRequest, PlanResult | None], PlanRequest] | None = None,
    ) -> PlanResult | None:
        """One executor step with the measured state ``req``. ``prepare(req, plan)`` turns it
        into the request a new solve starts from (e.g. the state predicted to the time the plan
        takes effect, and the command of ``plan`` then); it sees the plan in force *after* this
        tick's collection, i.e. the one the arbiter executes while the new solve runs."""
        out: PlanResult | None = None
        if self._pending is not None:
            out = self._collect(t_s, req)
        plan = self._plan
        if plan is not None and plan.status in ("ok", "buffered") and t_s > plan.t_end_s:
            out = self._safe_stop(t_s, req, plan)
        if self._pending is None and self._abandoned is None and self._due(t_s):
            self._start(t_s, prepare(req, self._plan) if prepare is not None else req)
            if self._pending is not None and self.p.latency_mode == "emulated":
                # a zero-latency emulated solve is available within this very tick
                nxt = self._collect(t_s, req) if self._pending.ready_s <= t_s else None
                out = nxt if nxt is not None else out
        return out

    def current(self, t_s: float) -> PlanResult | None:
        """The plan in force at t_s (buffered solution or safe stop), or None before the first."""
        return self._plan

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    # --- internals -----------------------------------------------------------------------------
    def _due(self, t_s: float) -> bool:
        return t_s >= self._last_start_s + self.p.replan_period_s - 1e-9

    def _latency(self, res: PlanResult | None) -> float:
        src = self.p.latency_source
        if src == "fixed":
            return self.p.latency_s
        if src == "samples":
            return float(self._rng.choice(self.p.latency_samples_s))
        ms = res.solve_time_ms if res is not None else 0.0
        return ms / 1e3 if math.isfinite(ms) else self.p.timeout_s

    def _safe_plan_call(self, req: PlanRequest) -> PlanResult | None:
        try:
            return self.planner.plan(req)
        except Exception:  # a crashing planner is a failed solve, never a crashed executor
            return None

    def _start(self, t_s: float, req: PlanRequest) -> None:
        self._last_start_s = t_s
        self.stats["solves"] += 1
        if self.p.latency_mode == "emulated":
            res = self._safe_plan_call(req)
            lat = self._latency(res)
            self.latencies_s.append(lat)
            self._pending = _Pending(t_s, req, ready_s=t_s + lat, result=res)
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="nmpc")
            fut = self._pool.submit(self._safe_plan_call, req)
            self._pending = _Pending(t_s, req, future=fut)

    def _collect(self, t_s: float, req: PlanRequest) -> PlanResult | None:
        pend = self._pending
        assert pend is not None
        elapsed = t_s - pend.t_start_s
        if self.p.latency_mode == "emulated":
            if pend.ready_s - pend.t_start_s > self.p.timeout_s and elapsed >= self.p.timeout_s:
                self._pending = None
                self.stats["timeouts"] += 1
                return self._on_failure(t_s, req, pend.result, "timeout")
            if t_s < pend.ready_s:
                return None
            res = pend.result
        else:
            fut = pend.future
            assert fut is not None
            if not fut.done():
                if elapsed > self.p.timeout_s:
                    self._pending = None
                    self._abandoned = fut
                    fut.add_done_callback(self._clear_abandoned)
                    self.stats["timeouts"] += 1
                    return self._on_failure(t_s, req, None, "timeout")
                return None
            res = fut.result()
            self.latencies_s.append(elapsed)
        self._pending = None
        if res is None or res.status != "ok" or not res.finite():
            return self._on_failure(t_s, req, res, "failed")
        self.stats["ok"] += 1
        self._plan = self._bridge(t_s, self._truncate(res), self._plan)
        return self._plan

    def _bridge(self, t_s: float, res: PlanResult, prev: PlanResult | None) -> PlanResult:
        """A plan stamped later than now (its solve started from the state predicted to a time
        it beat) is prefixed with the plan in force up to its t0: that is what the solve assumed
        would execute meanwhile, and the consumer then has a sample for every time from now on."""
        if res.t0_s <= t_s + 1e-9:
            return res
        k = math.ceil((res.t0_s - t_s) / res.dt_s - 1e-9)
        t0 = res.t0_s - k * res.dt_s
        tq = t0 + res.dt_s * np.arange(k)
        if prev is not None and prev.status in ("ok", "buffered"):
            head = [prev.sample(float(t)) for t in tq]
            d_head = np.array([h[0] for h in head])
            u_head = np.array([h[1] for h in head])
        else:
            d_head = np.full(k, res.delta_a_rad[0])
            u_head = np.full(k, res.speed_mps[0])
        return replace(
            res,
            t0_s=float(t0),
            delta_a_rad=np.concatenate([d_head, res.delta_a_rad]),
            speed_mps=np.concatenate([u_head, res.speed_mps]),
        )

    def _clear_abandoned(self, fut: Future) -> None:
        if self._abandoned is fut:
            self._abandoned = None

    def _truncate(self, res: PlanResult) -> PlanResult:
        n = math.floor(self.p.control_horizon_s / res.dt_s + 1e-9) + 1
        return replace(
            res, delta_a_rad=np.array(res.delta_a_rad[:n]), speed_mps=np.array(res.speed_mps[:n])
        )

    def _on_failure(self, t_s: float, req: PlanRequest, res: PlanResult | None, why: str):
        self.stats["failed"] += 1
        plan = self._plan
        solver = res.solver if res is not None else "none"
        solve_time_ms = (
            res.solve_time_ms
            if res is not None and math.isfinite(res.solve_time_ms)
            else (t_s - self._last_start_s) * 1e3
        )
        iterations = res.iterations if res is not None else 0
        if plan is not None and plan.status in ("ok", "buffered") and t_s <= plan.t_end_s:
            self._plan = replace(
                plan,
                status="buffered",
                cost=plan.cost,
                solver=solver,
                solve_time_ms=solve_time_ms,
                iterations=iterations,
            )
            return self._plan
        if plan is not None and plan.status == "safe-stop":
            return None  # already stopping; keep that plan
        return self._safe_stop(t_s, req, plan)

    def _safe_stop(self, t_s: float, req: PlanRequest, last: PlanResult | None) -> PlanResult:
        """Decelerate to standstill within a_x,min(u), holding the last planned steering angle."""
        self.stats["safe_stops"] += 1
        np_, p = self.np_, self.p
        lim = np_.limits
        dt = np_.plan_dt_s
        if last is not None and len(last.delta_a_rad):
            delta = float(last.delta_a_rad[-1])
        else:
            delta = req.delta_rad if math.isfinite(req.delta_rad) else 0.0
        delta = float(np.clip(delta, -lim.delta_max_rad, lim.delta_max_rad))
        u = float(np.clip(req.u_mps, 0.0, lim.u_max_mps)) if math.isfinite(req.u_mps) else 0.0
        a = float(req.ax_mps2) if math.isfinite(req.ax_mps2) else 0.0
        a = min(a, 0.0)
        speeds = [u]
        hold_left = p.safe_stop_hold_s
        while len(speeds) < 1990:
            amin = ax_bounds(max(u, 0.0), np_)[0]
            target = max(p.safe_stop_ax_mps2, amin)
            a = max(a - lim.jerk_max_mps3 * dt, target)
            u = max(u + a * dt, 0.0)
            speeds.append(u)
            if u <= 0.0:
                hold_left -= dt
                if hold_left <= 0.0:
                    break
        sp = np.array(speeds)
        self._plan = PlanResult(
            t_s, dt, np.full(len(sp), delta), sp, "safe-stop", "safe-stop", 0.0, 0, 0.0
        )
        return self._plan
