"""The pupil baseline step with a person: the experimenter service records the eye-tracker
host's `eyes/gaze` over a real Zenoh router (in the background, its progress in the session's
state), journals the result, and the trials after it run with the baseline. A tracker that
sends nothing fails the step, which stays due."""

from __future__ import annotations

import threading
import time

import pytest
from fastapi.testclient import TestClient

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import GazeSample, unstamped
from services.experimenter_api.main import Runtime, create_app
from services.experimenter_api.settings import Settings

H = {"Authorization": "Bearer exp-token"}
STUDY = {
    "name": "eyes",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "estimator", "max_time_s": 10.0},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "modified", "set": {"consolidation": "modified"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["1", "2"],
    "training": [],
    "session": {"ssq": {"before": False, "after": False}, "demographics": False,
                "wheel_setup": False, "eye_setup": "yes", "pupil_baseline_s": 1.5,
                "pupil_baseline_recordings": 2},
}  # fmt: skip


class Tracker(threading.Thread):
    """The eye-tracker host: 30 Hz samples with fixed pupils (left 4.0, right 4.4 mm)."""

    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        self.endpoint = endpoint
        self.stop = threading.Event()
        self.sent = 0

    def run(self) -> None:
        with open_session(BusArgs(connect=[self.endpoint])) as s:
            bus = Bus(s, "eyes", "")
            while not self.stop.is_set():
                msg = GazeSample(header=unstamped(), t_device_s=time.monotonic(), x_px=900.0,
                                 y_px=400.0, aoi="driving", pupil_left_mm=4.0, pupil_right_mm=4.4,
                                 valid=True, device="test")  # fmt: skip
                bus.publish("eyes/gaze", msg, 0.0)
                self.sent += 1
                time.sleep(1 / 30)
            bus.close()


def _session(app) -> int:
    assert app.post("/api/studies", json=STUDY, headers=H).status_code == 201
    app.post("/api/participants", json={}, headers=H)
    s = app.post("/api/sessions", json={"participant": "sub-01", "study": "eyes",
                                        "executor": "realtime"}, headers=H).json()  # fmt: skip
    p = {"Authorization": f"Bearer {s['participant_token']}"}
    assert app.post("/api/participant/consent", json={"agree": True}, headers=p).status_code == 200
    st = app.get(f"/api/sessions/{s['id']}", headers=H).json()
    assert st["due"]["step"] == "eye_calibration"
    app.post(f"/api/sessions/{s['id']}/setup/eye_calibration", json={"ok": True}, headers=H)
    return s["id"]


def _until_idle(app, sid: int, timeout_s: float = 30.0) -> tuple[dict, list[dict]]:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = app.get(f"/api/sessions/{sid}", headers=H).json()
        seen.append(st)
        if st["phase"] == "idle":
            return st, seen
        time.sleep(0.1)
    raise AssertionError("the recording did not end")


@pytest.mark.bus
def test_pupil_baseline_recorded_from_the_bus(tmp_path, router):
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token",
                        connect=[router])  # fmt: skip
    tracker = Tracker(router)
    with TestClient(create_app(settings)) as app:  # its runtime on the router, no deployment
        sid = _session(app)
        st = app.get(f"/api/sessions/{sid}", headers=H).json()
        assert st["due"] == {"kind": "setup", "step": "pupil_baseline",
                             "detail": {"recordings": 2, "seconds": 1.5}}  # fmt: skip

        # 1. no tracker on the bus: the step fails with the reason and stays due
        r = app.post(f"/api/sessions/{sid}/setup/pupil_baseline", json={"measure": True},
                     headers=H)  # fmt: skip
        assert r.status_code == 200, r.json()
        assert r.json()["setup"] == {"step": "pupil_baseline",
                                                              "measuring": True}  # fmt: skip
        # a second request while it records is refused, nothing lost
        again = app.post(f"/api/sessions/{sid}/setup/pupil_baseline", json={"measure": True},
                         headers=H)  # fmt: skip
        assert again.status_code == 409
        st, _ = _until_idle(app, sid)
        assert st["due"]["step"] == "pupil_baseline"
        assert not st["setup"]["pupil_baseline"]["ok"]
        assert "fewer than" in st["setup"]["pupil_baseline"]["error"]
        assert "pupil_baseline not passed" in st["error"]

        # 2. the tracker sends: two recordings, progress on the way, the baseline journaled
        tracker.start()
        time.sleep(1.0)
        assert tracker.is_alive() and tracker.sent > 10
        app.post(f"/api/sessions/{sid}/setup/pupil_baseline", json={"measure": True}, headers=H)
        st, seen = _until_idle(app, sid)
        tracker.stop.set()
        progress = [s["measuring"] for s in seen if s["measuring"].get("recording")]
        assert {p["recording"] for p in progress} == {1, 2}
        assert all(p["of"] == 2 and p["seconds"] == 1.5 for p in progress)
        res = st["setup"]["pupil_baseline"]
        assert res["ok"], res
        assert res["left_mm"] == pytest.approx(4.0) and res["right_mm"] == pytest.approx(4.4)
        # about 45 samples a recording at 30 Hz (what arrived during the pause is not counted)
        assert all(35 <= r["samples"] <= 50 for r in res["recordings"]), res["recordings"]
        assert st["due"]["kind"] == "trial"
        assert st["due"]["pupil_baseline"] == {"left_mm": pytest.approx(4.0),
                                               "right_mm": pytest.approx(4.4),
                                               "n_samples": res["n_samples"]}  # fmt: skip
        assert st["phase"] == "idle" and st["measuring"] == {}


def test_measuring_needs_a_deployment(tmp_path):
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token")
    with TestClient(create_app(settings, Runtime(settings))) as app:
        sid = _session(app)
        r = app.post(f"/api/sessions/{sid}/setup/pupil_baseline", json={"measure": True},
                     headers=H)  # fmt: skip
        assert r.status_code == 422 and "no deployment" in r.json()["detail"]
        # a step not due now is refused without a recording
        r = app.post(f"/api/sessions/{sid}/setup/wheel", json={"measure": True}, headers=H)
        assert r.status_code in (409, 422)


def test_an_abort_while_recording_keeps_nothing_of_the_step(tmp_path):
    """The participant withdraws during the recording: the session ends, the recording's result
    is not journaled, the worker ends and the state says why."""
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token")
    with TestClient(create_app(settings, Runtime(settings))) as app:
        sid = _session(app)
        go = threading.Event()

        def record(progress):
            progress({"recording": 1, "of": 2, "elapsed_s": 0.0, "seconds": 1.5, "samples": 0})
            go.wait(10)
            return {"left_mm": 4.0, "right_mm": 4.4, "n_samples": 90}, True

        sessions = app.app.state.sessions
        sessions.measure(sid, "pupil_baseline", record)
        st = app.get(f"/api/sessions/{sid}", headers=H).json()
        assert st["phase"] == "measuring" and st["measuring"]["recording"] == 1
        r = app.post(f"/api/sessions/{sid}/abort", json={"reason": "withdrew"}, headers=H)
        assert r.status_code == 200
        go.set()
        st, _ = _until_idle(app, sid)
        assert st["due"]["kind"] == "done" and "not kept" in st["error"]
        assert "pupil_baseline" not in st["setup"]
