"""The whole stack in real time against its budgets: one trial of the all-in-one profile (router
and one OS process per service), then from its log: every topic's rate per publisher against the
topic table, sequence gaps, each service's loop lag and the NMPC's solve time.

The budgets are generous for a loaded 2-core machine yet catch a rate off by a factor of 2 (docs/
testing.md). Rates are measured on the recorder's receive times between the first and the last
message of each (key, publisher), after the start-up second.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import pytest

from masc.lab.trial import run_realtime
from masc.runtime.bus import free_port
from masc.runtime.mcaplog import read_log
from schemas import TOPICS, TrialConfig
from services.autonomy.nmpc_model import load_nmpc_params

pytestmark = [pytest.mark.bus, pytest.mark.slow]


@dataclass(frozen=True)
class Budgets:
    #: a periodic topic (rate_hz > 0 in schemas/topics.py): measured within +-20 % of its rate
    rate_tolerance: float = 0.2
    #: aperiodic topics (rate_hz = 0): at most this rate (Hz) per publisher. The start command is
    #: repeated once a second; the surveillance screen changes every few seconds and is re-sent
    #: once a second; trial events are rare.
    aperiodic_max_hz: tuple[tuple[str, float], ...] = (
        ("trial/control", 1.5),
        ("surveillance/set", 3.0),
        ("surveillance/screen", 1.0),
        ("surveillance/outcome", 1.0),
        ("surveillance/response", 2.0),
        ("vehicle/event", 1.0),
        ("eyes/status", 1.0),
    )
    #: the NMPC publishes one plan per finished solve (as fast as it solves, config/nmpc.yaml
    #: receding.replan_period_s = 0), not at the table's 10 Hz of the geometric planner
    solver_paced: tuple[tuple[str, float, float], ...] = (("autonomy/plan", 2.0, 50.0),)
    #: sequence numbers missing in the log and counted by the services' inboxes: at most this
    #: fraction of each (key, publisher)'s messages (plus 2, for a sample lost at start or stop)
    seq_gap_fraction: float = 0.01
    #: each service's loop lag p99 (its last system/status: the last 1000 loops) at most this
    #: many periods or this many ms, whichever is more; and at most this fraction of its loops
    #: overran (fell a frame behind). Measured on the loaded 2-core machine: p99 up to 28 ms
    #: at 100 Hz and 88 ms for the autonomy's 50 Hz loop (its latency prediction runs in the
    #: loop while IPOPT solves in a thread), overruns under 1 %.
    lag_p99_periods: float = 5.0
    lag_p99_floor_ms: float = 40.0
    overrun_fraction: float = 0.05
    #: NMPC (IPOPT) solve time of the published plans, ms: median and p95, and the share of
    #: plans that took longer than IPOPT's wall-clock budget (config/nmpc.yaml timeout_s: a plan
    #: can exceed it with a cold retry or a re-anchored re-solve; the loaded machine showed
    #: single plans of 570-900 ms, so the maximum is no budget).
    solve_median_ms: float = 60.0
    solve_p95_ms: float = 300.0
    solve_over_budget_fraction: float = 0.02


BUDGETS = Budgets()
#: the first second after the epoch is start-up (first samples, the first solve): not measured
SETTLE_S = 1.0


def _cfg() -> TrialConfig:
    return TrialConfig(
        trial_id="budgets",
        track="gen:3:450",
        driver="preview",
        autonomy="nmpc",
        consolidation="adaptive",
        speed="low",
        workload="known:50",
        obstacles=True,
        obstacle_count=1,
        urgency="low",
        max_time_s=45.0,
    )


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    out = tmp_path_factory.mktemp("budgets")
    port = free_port()
    res = run_realtime(_cfg(), out, process_args={"surveillance_page": ["--port", str(port)]})
    log = list(read_log(out / "trial.mcap"))
    assert res.sim_s > 30.0, f"the trial ended after {res.sim_s:.1f} s ({res.stopped_by})"
    return log


def _by_publisher(log) -> dict[tuple[str, str], list[tuple[float, int]]]:
    out: dict[tuple[str, str], list[tuple[float, int]]] = defaultdict(list)
    for key, msg, t_ns in log:
        out[(key, msg.header.source)].append((t_ns / 1e9, msg.header.seq))
    return out


def _rate(samples: list[tuple[float, int]]) -> float | None:
    t = [s for s, _ in samples if s >= SETTLE_S]
    if len(t) < 3 or t[-1] - t[0] <= 0:
        return None
    return (len(t) - 1) / (t[-1] - t[0])


def measured_rates(log) -> dict[tuple[str, str], float | None]:
    return {kp: _rate(s) for kp, s in _by_publisher(log).items()}


def rate_violations(rates: dict[tuple[str, str], float | None], b: Budgets = BUDGETS) -> list[str]:
    """Every (key, publisher) whose measured rate breaks its budget."""
    aperiodic = dict(b.aperiodic_max_hz)
    paced = {k: (lo, hi) for k, lo, hi in b.solver_paced}
    bad = []
    for (key, src), hz in sorted(rates.items()):
        spec = TOPICS[key]
        if hz is None:
            if spec.rate_hz > 0:
                bad.append(f"{key} from {src}: too few messages to measure a rate")
            continue
        if key in paced:
            lo, hi = paced[key]
            if not lo <= hz <= hi:
                bad.append(f"{key} from {src}: {hz:.1f} Hz outside [{lo}, {hi}] Hz")
        elif spec.rate_hz > 0:
            if abs(hz / spec.rate_hz - 1.0) > b.rate_tolerance:
                bad.append(
                    f"{key} from {src}: {hz:.1f} Hz, the topic table says {spec.rate_hz:g} Hz "
                    f"(+-{100 * b.rate_tolerance:.0f} %)"
                )
        elif hz > aperiodic.get(key, 0.0):
            bad.append(f"{key} from {src}: {hz:.1f} Hz, at most {aperiodic.get(key, 0.0)} Hz")
    return bad


def test_measured_figures(trial, capsys):
    """Not a check: the figures, for `pytest -s` and docs/testing.md."""
    with capsys.disabled():
        print("\nmeasured rates (Hz) per key and publisher:")
        for (k, src), hz in sorted(measured_rates(trial).items()):
            nominal = TOPICS[k].rate_hz
            shown = "-" if hz is None else f"{hz:7.2f}"
            print(f"  {k:24s} {src:14s} {shown:>7s}  (table {nominal:g})")
        print("loop lag p99 (ms) per service:")
        for svc, st in sorted(_last_status(trial).items()):
            print(f"  {svc:14s} {st.lag_p99_ms:6.2f}  (period {st.period_s * 1e3:.0f} ms)")
        ms = [m.solve_time_ms for k, m, _ in trial if k == "autonomy/plan" and m.status == "ok"]
        if ms:
            a = np.array(ms)
            print(
                f"NMPC solve: {a.size} solves, median {np.median(a):.1f} ms, "
                f"p95 {np.percentile(a, 95):.1f} ms, max {a.max():.1f} ms"
            )
        gaps = {svc: sum(st.seq_gaps.values()) for svc, st in sorted(_last_status(trial).items())}
        print(f"sequence gaps per service inbox: {gaps}")


def test_every_topic_at_its_rate(trial):
    rates = measured_rates(trial)
    publishers = {src for _, src in rates}
    assert {"vehicle", "wheel_gateway", "arbiter", "autonomy", "driver", "workload"} <= publishers
    assert {"surveillance", "runner"} <= publishers  # the start command: the runner
    bad = rate_violations(rates)
    table = "\n".join(
        f"  {k:24s} {s:14s} {'-' if v is None else f'{v:7.2f}'} Hz" for (k, s), v in rates.items()
    )
    assert not bad, "\n".join(bad) + "\nmeasured:\n" + table


def test_rate_budgets_catch_a_factor_of_two():
    """The tolerance is tight enough: half or twice a periodic topic's rate is a violation, and so
    is the start command at twice its repetition rate."""
    for key, spec in TOPICS.items():
        if spec.rate_hz > 0 and key not in dict((k, 0) for k, _, _ in BUDGETS.solver_paced):
            for f in (0.5, 2.0):
                assert rate_violations({(key, "x"): f * spec.rate_hz}), (key, f)
            assert not rate_violations({(key, "x"): spec.rate_hz})
    assert rate_violations({("trial/control", "runner"): 2.0})
    assert not rate_violations({("trial/control", "runner"): 1.0})
    assert rate_violations({("autonomy/speed_limit", "autonomy"): 50.0})


def test_sequence_gaps(trial):
    bad = []
    for (key, src), samples in _by_publisher(trial).items():
        seqs = sorted(s for _, s in samples)
        missing = (seqs[-1] - seqs[0] + 1) - len(set(seqs))
        allowed = 2 + BUDGETS.seq_gap_fraction * len(seqs)
        if missing > allowed:
            bad.append(f"log: {key} from {src}: {missing} of {len(seqs) + missing} missing")
    last = _last_status(trial)
    for svc, st in last.items():
        for key, gaps in st.seq_gaps.items():
            spec = TOPICS[key]
            n = max(spec.rate_hz, 1.0) * st.loops * st.period_s
            if gaps > 2 + BUDGETS.seq_gap_fraction * n:
                bad.append(f"{svc}'s inbox: {key}: {gaps} gaps in about {n:.0f} messages")
    assert not bad, "\n".join(bad)


def _last_status(log):
    last = {}
    for key, msg, _ in log:
        if key == "system/status":
            last[msg.service] = msg
    return last


def test_loop_lag_per_service(trial):
    last = _last_status(trial)
    assert {"vehicle", "wheel_gateway", "arbiter", "autonomy", "driver", "workload"} <= set(last)
    bad = []
    for svc, st in sorted(last.items()):
        budget = max(BUDGETS.lag_p99_periods * st.period_s * 1e3, BUDGETS.lag_p99_floor_ms)
        if st.lag_p99_ms > budget:
            bad.append(
                f"{svc}: lag p99 {st.lag_p99_ms:.2f} ms > {budget:.1f} ms "
                f"(period {st.period_s * 1e3:.0f} ms)"
            )
        if st.overruns > BUDGETS.overrun_fraction * st.loops:
            bad.append(f"{svc}: {st.overruns} overruns in {st.loops} loops")
    assert not bad, "\n".join(bad)


def test_nmpc_solve_time(trial):
    plans = [m for k, m, _ in trial if k == "autonomy/plan" and m.status == "ok"]
    assert len(plans) > 50 and all("ipopt" in p.solver for p in plans)
    ms = np.array([p.solve_time_ms for p in plans])
    assert np.median(ms) <= BUDGETS.solve_median_ms, f"median {np.median(ms):.1f} ms"
    assert np.percentile(ms, 95) <= BUDGETS.solve_p95_ms, f"p95 {np.percentile(ms, 95):.1f} ms"
    over = float(np.mean(ms > 1e3 * load_nmpc_params().timeout_s))
    assert over <= BUDGETS.solve_over_budget_fraction, f"{100 * over:.1f} % over IPOPT's budget"
