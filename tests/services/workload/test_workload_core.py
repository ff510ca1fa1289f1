"""WorkloadCore states: calibrating -> ok; gaze stops -> no-eye-data within 1 s; resumes -> ok;
degraded when pupils are lost; tracker disconnect/reconnect through the eyes adapter."""

from __future__ import annotations

import pytest

from masc.lab.workload_sim import load_simulation_params, simulate_sessions
from masc.runtime.core import Inputs
from masc.runtime.inprocess import InProcessRunner
from schemas import TrialConfig
from schemas.workload import GazeSample, GazeSampleData, WorkloadEstimate
from services.eyes.core import EyesCore
from services.eyes.link import TrackerLink
from services.eyes.sources import SimulatedEyesSource
from services.participant.eyes import EyeModel, EyeParams, load_eye_population
from services.workload.core import GAZE, OUT, WorkloadCore
from services.workload.features import PupilBaseline
from services.workload.params import load_workload_params
from services.workload.train import train
from world.screen import load_layout

SMALL = {"models": {"hmm_iterations": 15}}
SMALL_SIM = {"block_s": 30.0}


@pytest.fixture(scope="module")
def setup():
    params = load_workload_params(SMALL)
    layout = load_layout()
    sessions = simulate_sessions(4, 5, params, layout, load_simulation_params(SMALL_SIM))
    bundle = train(sessions[:3], params, layout)
    return params, layout, bundle, sessions[3]


def _drive(core, inp, samples, t_from, t_to, deliver=True, mutate=None):
    """Step the core at 10 Hz from t_from to t_to, delivering samples up to each step time."""
    out = []
    k = 0
    t = t_from
    while t <= t_to + 1e-9:
        while deliver and k < len(samples) and samples[k].t_device_s <= t + 1e-9:
            s = samples[k] if mutate is None else mutate(samples[k])
            inp.deliver(GAZE, GazeSample.from_data(s, "simulated"), s.t_device_s)
            k += 1
        ((key, msg),) = core.step(t, inp)
        assert key == OUT and isinstance(msg, WorkloadEstimate)
        out.append((t, msg))
        inp.clear_queues()
        t = round(t + 0.1, 6)
    return out


def test_states_through_gap_and_recovery(setup):
    params, layout, bundle, sess = setup
    core = WorkloadCore(TrialConfig(workload="estimator"), bundle, sess.baseline, params, layout)
    inp = Inputs(core.inputs, core.deadlines)
    t0 = sess.samples[0].t_device_s
    samples = sess.samples
    first = _drive(core, inp, samples, t0 + 0.1, t0 + 10.0)
    assert first[0][1].state == "calibrating"
    assert first[0][1].header.valid is False
    assert all(m.state == "calibrating" for t, m in first if t < t0 + 3.9)
    assert first[-1][1].state == "ok" and first[-1][1].header.valid
    assert set(first[-1][1].model_probs) == set(bundle.names)

    # gaze stops: no-eye-data within 1 s, never valid while stale
    gap = _drive(core, inp, samples, t0 + 10.1, t0 + 14.0, deliver=False)
    t_stale = next(t for t, m in gap if m.state == "no-eye-data")
    assert t_stale - (t0 + 10.0) <= 1.0
    assert all(m.state == "no-eye-data" and not m.header.valid for t, m in gap if t >= t_stale)

    # samples flow again: back to ok
    rest = [s for s in samples if s.t_device_s > t0 + 14.0]
    back = _drive(core, inp, rest, t0 + 14.1, t0 + 24.0)
    assert back[-1][1].state == "ok"
    t_ok = next(t for t, m in back if m.state == "ok")
    assert t_ok - (t0 + 14.0) <= 3.0  # the window needs min_coverage (50 % of 4 s) of samples


def test_degraded_when_pupils_lost(setup):
    params, layout, bundle, sess = setup
    core = WorkloadCore(TrialConfig(workload="estimator"), bundle, sess.baseline, params, layout)
    inp = Inputs(core.inputs, core.deadlines)

    def no_pupil(s: GazeSampleData) -> GazeSampleData:
        return GazeSampleData(s.t_device_s, s.x_px, s.y_px, s.aoi, None, None, s.valid)

    t0 = sess.samples[0].t_device_s
    out = _drive(core, inp, sess.samples, t0 + 0.1, t0 + 8.0, mutate=no_pupil)
    last = out[-1][1]
    assert last.state == "degraded" and not last.header.valid
    assert "svm_pupil" not in last.model_probs and "hmm_gaze" in last.model_probs


def test_calibrating_until_in_trial_baseline(setup):
    _params, layout, bundle, sess = setup
    p = load_workload_params({**SMALL, "output": {"baseline_in_trial_s": 6.0}})
    core = WorkloadCore(TrialConfig(workload="estimator"), bundle, None, p, layout)
    inp = Inputs(core.inputs, core.deadlines)
    t0 = sess.samples[0].t_device_s
    out = _drive(core, inp, sess.samples, t0 + 0.1, t0 + 9.0)
    assert all(m.state == "calibrating" for t, m in out if t < t0 + 5.9)
    assert out[-1][1].state == "ok"
    assert core.est.baseline is not None


def test_tracker_disconnect_and_reconnect_in_process(setup):
    """Eyes adapter (simulated tracker) + workload core stepped together; the tracker is unplugged
    for 3 s: the estimate reports no-eye-data within 1 s, the link reports the disconnect and the
    reconnect, and the estimate returns to ok."""
    params, layout, bundle, _ = setup
    pop = load_eye_population()
    model = EyeModel(EyeParams.draw(pop, 77), seed=77, layout=layout)
    src = SimulatedEyesSource(
        model, lambda t: ("surveillance" if int(t) % 5 == 0 else "driving", 0.5)
    )
    link = TrackerLink(src, retry_s=0.5, silence_s=1.0)
    eyes = EyesCore(link)
    # the protocol's baseline recording: 30 s looking at the road before the trial
    rec = [model.sample(-30.0 + k / 30, "driving", 0.0) for k in range(900)]
    baseline = PupilBaseline.from_samples([rec])
    work = WorkloadCore(TrialConfig(workload="estimator"), bundle, baseline, params, layout)
    runner = InProcessRunner([eyes, work], trial_id="t")
    states: list[tuple[float, str]] = []
    unplugged = replugged = None
    while runner.k * runner.dt < 20.0:
        t = runner.k * runner.dt
        if unplugged is None and t >= 8.0:
            src.unplug()  # cable pulled: reads and reconnects fail
            unplugged = t
        if replugged is None and t >= 11.0:
            src.replug()
            replugged = t
        for key, msg in runner.tick():
            if key == OUT:
                states.append((t, msg.state))
    events = [e.state for e in eyes.recent_events]
    assert events[:2] == ["connecting", "connected"]
    assert "disconnected" in events and events[-1] == "reconnected"
    t_no = next(t for t, s in states if t > unplugged and s == "no-eye-data")
    assert t_no - unplugged <= 1.0
    assert states[-1][1] == "ok"
    assert all(s != "ok" for t, s in states if t_no <= t < replugged)


def test_one_model_alone_is_the_estimate_experiment_2_ran(setup):
    """fusion `hmm_gaze`: the HMM's calibrated P(high) alone makes the window's evidence, and the
    estimate is `ok` with that one model."""
    params, layout, bundle, sess = setup
    hmm = bundle.single("hmm_gaze")
    assert hmm.names == ("hmm_gaze",)
    core = WorkloadCore(TrialConfig(workload="estimator"), hmm, sess.baseline, params, layout)
    inp = Inputs(core.inputs, core.deadlines)
    t0 = sess.samples[0].t_device_s
    out = _drive(core, inp, sess.samples, t0 + 0.1, t0 + 10.0)
    last = out[-1][1]
    assert last.state == "ok" and set(last.model_probs) == {"hmm_gaze"}
    p = last.model_probs["hmm_gaze"]
    lo = hmm.fused_logit({"hmm_gaze": p}, 0.5)
    assert lo == pytest.approx(
        bundle.fused_logit({}, 0.5) - bundle.fusion_bias + _logit(p), abs=1e-9
    )
    with pytest.raises(ValueError):
        bundle.single("no_such_model")


def _logit(p: float) -> float:
    import math

    return math.log(p / (1.0 - p))


def test_a_tracker_restart_during_the_in_trial_baseline_does_not_stall_it(setup):
    """The tracker restarts 10 s into the trial, its clock starting again 1000 s earlier: the
    in-trial pupil baseline (30 s of tracker time) and the window go on on the new timeline, so
    the estimate is live about 30 s in, as without the restart (the elapsed times used to be
    reckoned across the two timelines, and it calibrated for the rest of the trial)."""
    from dataclasses import replace

    params, layout, bundle, sess = setup
    first_ok = {}
    for name, back in (("steady", 0.0), ("restarted", 1000.0)):
        core = WorkloadCore(TrialConfig(workload="estimator"), bundle, None, params, layout)
        inp = Inputs(core.inputs, core.deadlines)
        t0 = sess.samples[0].t_device_s
        samples = [s for s in sess.samples if s.t_device_s < t0 + 45.0]
        shifted = [replace(s, t_device_s=s.t_device_s - (back if s.t_device_s >= t0 + 10.0
                                                          else 0.0)) for s in samples]  # fmt: skip
        out = []
        k = 0
        for tick in range(450):
            t = t0 + 0.1 * tick
            while k < len(samples) and samples[k].t_device_s <= t + 1e-9:
                inp.deliver(GAZE, GazeSample.from_data(shifted[k], "simulated"),
                            samples[k].t_device_s)  # fmt: skip
                k += 1
            ((_, msg),) = core.step(t, inp)
            inp.clear_queues()
            out.append((t - t0, msg.state))
        first_ok[name] = next((t for t, st in out if st == "ok"), None)
    assert first_ok["steady"] is not None and first_ok["restarted"] is not None, first_ok
    assert abs(first_ok["restarted"] - first_ok["steady"]) < 1.0, first_ok
