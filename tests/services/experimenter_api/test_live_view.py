"""The dashboard's live view (services/experimenter_api/live_view.py), pure: bus messages at 100 Hz
become trace samples at 20 Hz with the newest values and their sources' sequence numbers;
health lists every process from liveliness, the launcher and its own status; the alerts a person
must not miss (emergency stop, obstacle hit, arbiter flags, a stale wheel, crashed processes, an
unreachable bus) appear and go; the surveillance accuracy counts per attempt."""

from __future__ import annotations

import itertools

import pytest
from masc_live_samples import arbiter, hdr, processes, speed_limit, status, vehicle, wheel

from schemas import EmergencyStop, SurveillanceOutcome, TrialConfig, TrialControl, VehicleEvent
from services.experimenter_api.hub import track_view
from services.experimenter_api.live_view import (
    HIT_ALERT_S,
    TRACE_PERIOD_NS,
    LiveView,
)
from world.track import load_track

MS = 1_000_000


def feed_100hz(view: LiveView, seconds: float, t0_ms: int = 0) -> list[dict]:
    """Vehicle, arbiter and wheel at 100 Hz, the speed limit at 10 Hz; a trace asked for after
    every message, as the hub does when it wakes."""
    out = []
    for k in range(int(seconds * 100)):
        t_ms = t0_ms + 10 * k
        t_ns = t_ms * MS
        t_s = t_ms / 1000
        seq = k + 1
        view.on_message("vehicle/state", vehicle(seq, t_s, x=0.125 * k), t_ns)
        view.on_message("arbiter/output", arbiter(seq, t_s, beta=0.5 + 0.001 * k), t_ns)
        view.on_message("wheel/state", wheel(seq, t_s), t_ns)
        if k % 10 == 0:
            sl = speed_limit(k // 10 + 1, t_s, 10 + k / 100)
            view.on_message("autonomy/speed_limit", sl, t_ns)
        tr = view.trace(t_ns)
        if tr is not None:
            out.append(tr)
    return out


def test_traces_at_20_hz_with_the_newest_values_and_their_sources():
    view = LiveView()
    tr = feed_100hz(view, 2.0)
    assert len(tr) == 40  # 2 s at 20 Hz: one every 5th message of 100 Hz
    gaps = {b["src"]["vehicle/state"]["seq"] - a["src"]["vehicle/state"]["seq"]
            for a, b in itertools.pairwise(tr)}  # fmt: skip
    assert gaps == {TRACE_PERIOD_NS // (10 * MS)}
    last = tr[-1]
    k = last["src"]["vehicle/state"]["seq"] - 1
    assert last["speed_mps"] == 12.5 and last["x_m"] == pytest.approx(0.125 * k)
    assert last["beta"] == pytest.approx(0.5 + 0.001 * k)
    assert last["src"]["arbiter/output"]["seq"] == k + 1
    assert last["speed_limit_mps"] == pytest.approx(10 + (k - k % 10) / 100)
    assert last["src"]["vehicle/state"]["source"] == "vehicle"
    assert last["tau_h_nm"] == 0.1 and last["tau_a_nm"] == 0.4 and last["w"] == 50.0
    assert last["trial"] == "t1" and [t["id"] for t in tr] == list(range(1, 41))
    # the path so far: one point per trace sample
    assert len(view.path) == 40 and view.path[-1] == (last["x_m"], last["y_m"])
    # the messages after the last sample go out with the next one; then nothing is new
    trailing = view.trace(10**12)
    assert trailing is not None and trailing["src"]["vehicle/state"]["seq"] == 200
    assert view.trace(2 * 10**12) is None


def test_a_new_attempt_starts_a_new_path_and_names_its_track():
    view = LiveView()
    feed_100hz(view, 0.5)
    assert view.path
    cfg = TrialConfig(trial_id="t2", track="gen:3:450", obstacle_count=2)
    ctl = TrialControl(header=hdr(1, "runner", "t2"), command="prepare", config=cfg)
    out = view.on_message("trial/control", ctl, 10**10)
    assert out == [{"type": "trial", "trial": "t2", "track": ("gen:3:450", True, 2)}]
    assert view.path == [] and view.trial_id == "t2"
    # the prepare repeats at 1 Hz: no second event
    assert view.on_message("trial/control", ctl, 2 * 10**10) == []
    tv = track_view(("gen:3:450", True, 2))
    tr = load_track("gen:3:450", True, 2)
    assert len(tv["obstacles"]) == 2 and tv["obstacles"][0] == pytest.approx(
        list(tr.obstacle_xy()[0]), abs=0.01)  # fmt: skip
    assert (tv["x"][0], tv["y"][0]) == (0.0, 0.0) and tv["length_m"] == round(tr.length_m, 1)


def test_health_lists_every_process_from_liveliness_launcher_and_status():
    view = LiveView()
    t = 5 * 10**9
    view.set_alive("vehicle", True)
    view.set_alive("arbiter", False)
    view.on_message("system/processes", processes(vehicle="running", autonomy="crashed",
                                                   workload="restarting"), t)  # fmt: skip
    # the stop is aperiodic: quiet is not stale
    view.on_message("system/status", status("vehicle", stale=("system/estop",)), t)
    view.on_message("system/status", status("autonomy", stale=("autonomy/plan",)), t)
    view.on_message("system/status", status("display", state="idle", stale=("vehicle/state",)), t)
    h = view.health(t, "ok", False)
    by = {p["name"]: p for p in h["processes"]}
    assert set(by) == {"vehicle", "arbiter", "autonomy", "workload", "display"}
    assert by["vehicle"]["alive"] is True and by["vehicle"]["launcher"] == "running"
    assert by["vehicle"]["state"] == "running" and by["vehicle"]["stale_inputs"] == []
    assert by["arbiter"]["alive"] is False and by["arbiter"]["state"] is None
    assert by["autonomy"]["stale_inputs"] == ["autonomy/plan"]
    # an idle service between attempts has no live inputs: not an alarm
    assert by["display"]["stale_inputs"] == []
    alerts = {a["id"]: a for a in h["alerts"]}
    assert alerts["proc-autonomy"]["level"] == "critical"
    assert "crashed" in alerts["proc-autonomy"]["text"]
    assert alerts["proc-workload"]["level"] == "warning"
    assert "gone" in alerts["proc-arbiter"]["text"]
    assert "proc-vehicle" not in alerts and "proc-display" not in alerts
    # a status 3 s old: that process went silent
    later = view.health(t + 4 * 10**9, "ok", False)
    assert {p["name"]: p for p in later["processes"]}["vehicle"]["status_stale"] is True


def test_alerts_appear_and_go():
    view = LiveView()
    t = 10**10
    feed_100hz(view, 0.2, t0_ms=t // MS)
    now = t + 200 * MS
    assert view.alerts(now, "ok", False) == []
    # the arbiter waits for the resume; the bus goes away; the stop is pressed
    view.on_message("arbiter/output", arbiter(999, 0.3, flags=["awaiting-resume", "odd"]), now)
    stop = EmergencyStop(header=hdr(1, "experimenter_api", ""), active=True, reason="test")
    out = view.on_message("system/estop", stop, now)
    assert out == [{"type": "estop", "active": True, "reason": "test"}]
    ids = [a["id"] for a in view.alerts(now, "unreachable", False)]
    assert ids[:3] == ["estop", "bus", "flag-awaiting-resume"] and "flag-odd" in ids
    assert [a["level"] for a in view.alerts(now, "ok", False)][-1] == "warning"  # the unknown flag
    # an obstacle hit, for HIT_ALERT_S
    ev = VehicleEvent(header=hdr(1, "vehicle", "t1"), kind="obstacle_hit", s_m=250.0, x_m=250.0,
                      y_m=0.0, obstacle_index=0)  # fmt: skip
    (sent,) = view.on_message("vehicle/event", ev, now)
    assert sent["kind"] == "obstacle_hit" and sent["obstacle_index"] == 0
    hit = [a for a in view.alerts(now, "ok", False) if a["id"].startswith("hit-")]
    assert hit and "obstacle 1" in hit[0]["text"] and "250 m" in hit[0]["text"]
    gone = now + int((HIT_ALERT_S + 1) * 1e9)
    assert not [a for a in view.alerts(gone, "ok", False) if a["id"].startswith("hit-")]
    # the wheel goes quiet while the vehicle runs on
    quiet = now + 600 * MS
    view.on_message("vehicle/state", vehicle(5000, 1.0, 10.0), quiet)
    assert "wheel-stale" in [a["id"] for a in view.alerts(quiet, "ok", False)]
    # the stop released: its alert goes
    view.on_message("system/estop", EmergencyStop(header=hdr(2, "experimenter_api", ""),
                                                  active=False), quiet)  # fmt: skip
    assert "estop" not in [a["id"] for a in view.alerts(quiet, "ok", False)]
    # the service's own stop flag counts too (a stop sent before the bus came back)
    assert view.alerts(quiet, "ok", True)[0]["id"] == "estop"


def test_surveillance_accuracy_so_far_per_attempt():
    view = LiveView()
    feed_100hz(view, 0.1)

    def outcome(k: int, correct: bool, trial: str = "t1") -> SurveillanceOutcome:
        return SurveillanceOutcome(header=hdr(k, "surveillance", trial), set_id=k, onset_s=1.0,
                                   deadline_s=3.0, truth="danger", answer="danger" if correct
                                   else "clear", response_time_s=0.8, correct=correct,
                                   timed_out=False)  # fmt: skip

    for k, ok in enumerate([True, True, False, True], start=1):
        out = view.on_message("surveillance/outcome", outcome(k, ok), 0)
    assert out[0]["accuracy_pct"] == 75.0 and out[0]["n"] == 4
    view.on_message("surveillance/outcome", outcome(9, False, "other"), 0)
    assert view.health(0, "ok", False)["surveillance"] == {"n": 4, "correct": 3, "timed_out": 0,
                                                         "accuracy_pct": 75.0}  # fmt: skip
