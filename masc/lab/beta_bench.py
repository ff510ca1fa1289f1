"""`masc bench beta`: beta's torque input, raw (Eq. 3.2 as printed) vs low-passed.

1. Step response: the arbiter core alone, w = 50, |tau_h| stepping from 0 to 1 Nm; the time beta
   takes to cover 90 % of its change (target: within 0.3 s).
2. Closed loop: one in-process trial with the simulated participant and the adaptive
   consolidation (Eq. 3.2, w known at 50), run once with each form of the input; the power of
   beta and of tau_ff above 2 Hz (one-sided periodogram of the 100 Hz arbiter output, mean
   removed) and the lane-keeping error of each run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from masc.runtime.config import load_params
from masc.runtime.core import Core, Inputs
from schemas import AutonomyPlan, TrialConfig, WheelState, WorkloadEstimate, unstamped
from services.arbiter.core import ArbiterCore
from services.arbiter.params import ArbiterParams

CHATTER_HZ = 2.0


def arbiter_params(mode: str) -> ArbiterParams:
    p = load_params("arbiter", ArbiterParams)
    return p.model_copy(update={"tau_h_filter": p.tau_h_filter.model_copy(update={"mode": mode})})


def step_response(mode: str, tau_step_nm: float = 1.0, t_step_s: float = 1.0) -> dict[str, float]:
    """beta of the arbiter core for a step of |tau_h| at t_step_s: its 90 % time (s)."""
    core = ArbiterCore(TrialConfig(consolidation="adaptive"), params=arbiter_params(mode))
    plan = AutonomyPlan(
        header=unstamped(), t0_s=0.0, dt_s=0.05, delta_a_rad=[0.0] * 80, speed_mps=[12.5] * 80,
        status="ok", solver="bench", solve_time_ms=0.0, iterations=0, cost=0.0,
    )  # fmt: skip
    est = WorkloadEstimate(
        header=unstamped(), w=50.0, e=1.0, p_high=0.0, model_probs={}, confidence=1.0,
        state="ok", source="known",
    )  # fmt: skip
    ts, betas = [], []
    for k in range(300):
        t = k * core.period_s
        inp = Inputs(core.inputs)
        tau = tau_step_nm if t >= t_step_s - 1e-9 else 0.0
        inp.deliver("wheel/state", WheelState.neutral(tau_h_nm=tau, backend="bench"), t)
        inp.deliver("autonomy/plan", plan, t)
        inp.deliver("workload/estimate", est, t)
        out = dict(core.step(t, inp))["arbiter/output"]
        ts.append(t)
        betas.append(out.beta)  # type: ignore[attr-defined]
    t_arr, b = np.asarray(ts), np.asarray(betas)
    b0, b1 = b[t_arr < t_step_s][-1], b[-1]
    target = b0 + 0.9 * (b1 - b0)
    after = (t_arr >= t_step_s) & (b <= target + 1e-12)
    t90 = float(t_arr[np.argmax(after)] - t_step_s) if after.any() else float("inf")
    return {"beta_before": float(b0), "beta_after": float(b1), "t90_s": t90}


def high_band_power(x: np.ndarray, fs_hz: float, f_lo_hz: float = CHATTER_HZ) -> float:
    """Power of x above f_lo_hz (mean removed; one-sided periodogram, summed)."""
    x = np.asarray(x, dtype=float) - float(np.mean(x))
    spec = np.abs(np.fft.rfft(x)) ** 2 / (fs_hz * x.size)
    f = np.fft.rfftfreq(x.size, 1.0 / fs_hz)
    df = f[1] - f[0] if f.size > 1 else 0.0
    return float(np.sum(spec[f > f_lo_hz]) * 2.0 * df)


def closed_loop(mode: str, cfg: TrialConfig, out: Path) -> dict[str, Any]:
    """One trial with `mode`'s torque input: high-band power of beta and tau_ff, lane keeping."""
    from masc.lab.processes import build_core, core_entries
    from masc.lab.trial import run_inprocess
    from masc.runtime import mcaplog

    cores: list[Core] = []
    for e in core_entries(cfg):
        if e.name == "arbiter":
            cores.append(ArbiterCore(cfg, params=arbiter_params(mode)))
        else:
            cores.append(build_core(e.name, cfg))
    res = run_inprocess(cfg, out, cores=cores)
    beta, tff = [], []
    for _k, m, _t in mcaplog.read_log(out / "trial.mcap", topics=("arbiter/output",)):
        if m.wheel_ok and m.plan_ok:  # type: ignore[attr-defined]
            beta.append(m.beta)  # type: ignore[attr-defined]
            tff.append(m.tau_ff_nm)  # type: ignore[attr-defined]
    fs = 1.0 / ArbiterCore.period_s
    return {
        "beta_power_above_2hz": high_band_power(np.asarray(beta), fs),
        "tau_ff_power_above_2hz_nm2": high_band_power(np.asarray(tff), fs),
        "beta_mean": float(np.mean(beta)),
        "lane_keeping_error_m": res.metrics["lane_keeping_error_m"],
        "obstacles_hit": res.metrics["obstacles_hit"],
    }


def bench_beta(track: str = "1", seconds: float = 100.0, autonomy: str = "geometric") -> dict:
    cfg = TrialConfig(
        trial_id="bench-beta", track=track, driver="model", autonomy=autonomy,  # type: ignore[arg-type]
        consolidation="adaptive", workload="known:50", speed="low", obstacles=True,
        max_time_s=seconds,
    )  # fmt: skip
    out: dict[str, Any] = {}
    for mode in ("raw", "lowpass"):
        for k, v in step_response(mode).items():
            out[f"{mode}_step_{k}"] = round(v, 3)
    with tempfile.TemporaryDirectory() as d:
        runs = {mode: closed_loop(mode, cfg, Path(d) / mode) for mode in ("raw", "lowpass")}
    for mode, r in runs.items():
        for k, v in r.items():
            out[f"{mode}_{k}"] = round(v, 5) if isinstance(v, float) else v
    for k in ("beta_power_above_2hz", "tau_ff_power_above_2hz_nm2"):
        lo = runs["lowpass"][k]
        out[f"{k}_reduction_x"] = round(runs["raw"][k] / lo, 1) if lo > 0 else None
    return out
