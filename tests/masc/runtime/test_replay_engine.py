"""masc.runtime.replay: the in-process runner's delivery rule on recorded messages."""

from __future__ import annotations

import json

import pytest

from masc.lab.processes import build_core, core_entries
from masc.lab.trial import run_inprocess
from masc.runtime.config import SETTINGS_ENV, raw_config
from masc.runtime.core import Core, Inputs, Output
from masc.runtime.mcaplog import read_log, read_metadata
from masc.runtime.replay import Recorded, receive_rule, replay
from schemas import TOPICS, HumanTorque, TrialConfig, WheelState, unstamped
from schemas.codec import encode


class Echo(Core):
    """Publishes, per step, how many wheel states it was given and the tracker's receive time."""

    name = "driver"
    inputs = ("wheel/state",)
    outputs = ("driver/torque",)

    def __init__(self, period_s: float = 0.01, done_after: int | None = None) -> None:
        self.period_s = period_s
        self.done_after = done_after
        self.steps = 0
        self.seen: list[tuple[float, int, float | None]] = []
        self.same = HumanTorque(header=unstamped(), tau_h_nm=0.0, hands_on=True)

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        self.steps += 1
        n = len(inp.drain("wheel/state"))
        self.seen.append((t_s, n, inp.trackers["wheel/state"].last_t))
        self.same.tau_h_nm = float(n)
        return [("driver/torque", self.same)]  # one object published again and again

    def shutdown(self, t_s: float) -> list[Output]:
        return [("driver/torque", HumanTorque(header=unstamped(), tau_h_nm=-1.0, hands_on=False))]

    def done(self) -> bool:
        return self.done_after is not None and self.steps >= self.done_after


def _wheel(ns: int) -> Recorded:
    return Recorded("wheel/state", WheelState.neutral(), ns)


def test_delivered_at_the_first_tick_after_receipt_with_their_receive_time():
    core = Echo()
    rec = [_wheel(0), _wheel(5_000_000), _wheel(10_000_000), _wheel(23_000_000)]
    out = replay(core, rec, 0.04, trial_id="t", rule="log_time")
    # t=0: nothing received before 0; t=0.01: 0 and 5 ms; t=0.02: 10 ms; t=0.03: 23 ms
    assert [(round(t, 3), n) for t, n, _ in core.seen] == [
        (0.0, 0),
        (0.01, 2),
        (0.02, 1),
        (0.03, 1),
        (0.04, 0),
    ]
    assert core.seen[3][2] == pytest.approx(0.023)
    assert [p.msg.tau_h_nm for p in out] == [0.0, 2.0, 1.0, 1.0, 0.0, -1.0]
    assert [p.msg.header.seq for p in out] == [1, 2, 3, 4, 5, 6]
    assert out[-1].shutdown and not any(p.shutdown for p in out[:-1])
    assert all(p.msg.header.source == "driver" and p.msg.header.trial_id == "t" for p in out)


def test_next_tick_rule_and_stride():
    """In-process logs: received at the tick after the one they were published in; a 50 ms core
    gets everything published since its last step."""
    core = Echo(period_s=0.05)
    rec = [_wheel(i * 10_000_000) for i in range(10)]
    replay(core, rec, 0.1, trial_id="t", rule="next_tick")
    assert [(round(t, 3), n) for t, n, _ in core.seen] == [(0.0, 0), (0.05, 5), (0.1, 5)]
    assert core.seen[1][2] == pytest.approx(0.05)  # published at 40 ms, received at 50 ms
    assert receive_rule("realtime") == "log_time"
    assert receive_rule("inprocess") == receive_rule("lockstep") == "next_tick"


def test_stops_when_done_and_shuts_down_at_the_last_tick():
    core = Echo(done_after=3)
    out = replay(core, [], 1.0, trial_id="t")
    assert core.steps == 3 and out[-1].shutdown and out[-1].t_s == pytest.approx(0.02)
    core = Echo(period_s=0.05)
    out = replay(core, [], 0.12, trial_id="t")
    assert [round(p.t_s, 3) for p in out] == [0.0, 0.05, 0.1, 0.12]  # shut down at the base tick


def test_a_frozen_core_is_not_stepped_and_gets_its_queued_inputs_after():
    """A frozen window: no tick inside it, and the first tick after it is given everything
    received meanwhile, with the times it was received at (as SIGSTOP then SIGCONT)."""
    core = Echo()
    rec = [_wheel(i * 10_000_000 + 1_000_000) for i in range(8)]  # 1, 11, ..., 71 ms
    replay(core, rec, 0.08, trial_id="t", frozen=[(0.02, 0.05)])
    assert [(round(t, 3), n) for t, n, _ in core.seen] == [
        (0.0, 0),
        (0.01, 1),
        (0.05, 4),  # 11, 21, 31 and 41 ms, queued while frozen
        (0.06, 1),
        (0.07, 1),
        (0.08, 1),
    ]
    assert core.seen[2][2] == pytest.approx(0.041)


def test_a_core_that_requests_its_exit_ends_the_replay():
    """As the real-time shell ends the process of a core with `exit_requested` set."""

    class Quits(Echo):
        exit_requested = False

        def step(self, t_s: float, inp: Inputs) -> list[Output]:
            self.exit_requested = t_s >= 0.03
            return super().step(t_s, inp)

    core = Quits()
    out = replay(core, [], 1.0, trial_id="t")
    assert core.steps == 4 and out[-1].shutdown and out[-1].t_s == pytest.approx(0.03)
    core = Quits()
    replay(core, [], 1.0, trial_id="t", stop_when_done=False)
    assert core.steps == 101


def test_other_keys_are_not_delivered():
    core = Echo()
    rec = [
        Recorded("driver/torque", HumanTorque(header=unstamped(), tau_h_nm=1.0, hands_on=True), 0),
        _wheel(0),
    ]
    replay(core, rec, 0.01, trial_id="t")
    assert [n for _, n, _ in core.seen] == [0, 1]


@pytest.fixture
def nmpc_without_wall_clock_budget(monkeypatch):
    """IPOPT's wall-clock budget lifted: a solve's outcome then depends on its inputs only, not on
    the machine's load (the trial and its replays solve the same problems at different times)."""
    monkeypatch.setenv(SETTINGS_ENV, json.dumps({"nmpc": {"timeout_s": 60.0}}))
    raw_config.cache_clear()
    yield
    monkeypatch.delenv(SETTINGS_ENV)
    raw_config.cache_clear()


@pytest.mark.slow
def test_replay_of_an_in_process_trial_reproduces_every_core(
    tmp_path, nmpc_without_wall_clock_budget
):
    """Each core replayed on the log of the in-process trial it ran in publishes exactly what it
    logged there (the solver's measured wall time aside)."""
    cfg = TrialConfig(
        trial_id="rp",
        track="gen:3:450",
        driver="model",
        autonomy="nmpc",
        consolidation="adaptive",
        speed="adaptive",
        workload="estimator",
        urgency="high",
        bias_m=0.5,
        max_time_s=6.0,
    )
    run_inprocess(cfg, tmp_path)
    path = tmp_path / "trial.mcap"
    assert TrialConfig.model_validate_json(read_metadata(path)["config"]) == cfg
    rec = [Recorded(k, m, t) for k, m, t in read_log(path)]
    t_end = max(r.log_time_ns for r in rec) / 1e9

    def canon(key, msg):
        if key == "autonomy/plan":
            msg = msg.model_copy(update={"solve_time_ms": 0.0})
        return encode(msg)

    for e in core_entries(cfg):
        core = build_core(e.name, cfg)
        out = replay(core, rec, t_end, trial_id=cfg.trial_id, rule=receive_rule(cfg.mode))
        for key in core.outputs:
            if not TOPICS[key].logged:
                continue  # not in the log (the participant's post-trial report)
            got = [canon(key, p.msg) for p in out if p.key == key]
            logged = [
                canon(key, r.msg) for r in rec if r.key == key and r.msg.header.source == core.name
            ]
            assert got == logged, f"{e.name} {key}"
            assert got or key in ("vehicle/event", "surveillance/response", "surveillance/outcome")
