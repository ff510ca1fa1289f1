"""A session with a person in real time, through the experimenter service on the all-in-one
deployment (a real router, `masc up` supervising long-lived services, the recorder): a scripted
torque source on the simulated wheel stands in for the person's hands. The pedal press starts a
trial, an obstacle hit restarts it (the study's rule), the experimenter's restart and abort work,
and every attempt has its MCAP log and metrics."""

from __future__ import annotations

import threading
import time

import pytest
from fastapi.testclient import TestClient

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.config import SETTINGS_ENV
from masc.runtime.mcaplog import is_finished, read_metadata
from schemas import HumanTorque, unstamped
from services.experimenter_api.main import Runtime, create_app
from services.experimenter_api.settings import Settings

STUDY = {
    "name": "people",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 60.0,
             "obstacle_count": 4},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "adaptive", "set": {"consolidation": "adaptive"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["1", "2"],
    "surveys": ["trust_scale"],
    "restart": {"on_obstacle_hit": True, "max_restarts": 3},
    "session": {"ssq": {"before": False, "after": False}, "demographics": False},
}  # fmt: skip


class Hands(threading.Thread):
    """The person's hands and foot: torque on the simulated wheel, the pedal on demand."""

    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        self.endpoint = endpoint
        self.trial = ""
        self.pedal = False
        self.stop = threading.Event()

    def run(self) -> None:
        with open_session(BusArgs(connect=[self.endpoint])) as s:
            bus = Bus(s, "driver", "")
            while not self.stop.is_set():
                msg = HumanTorque(header=unstamped(), tau_h_nm=0.0, hands_on=True,
                                  pedal=1.0 if self.pedal else 0.0)  # fmt: skip
                bus.publish("driver/torque", msg, 0.0, trial_id=self.trial)
                time.sleep(0.01)
            bus.close()


def _wait(fn, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.bus
@pytest.mark.slow
def test_human_session_pedal_hit_restart_abort(tmp_path, monkeypatch):
    port = free_port()
    # the surveillance page of the deployment on a free port (its processes read this)
    monkeypatch.setenv(SETTINGS_ENV, f'{{"surveillance": {{"page": {{"port": {free_port()}}}}}}}')
    settings = Settings(data=tmp_path / "lab", router_port=port, token="t0k3n-for-test")
    h = {"Authorization": "Bearer t0k3n-for-test"}
    hands = Hands(f"tcp/127.0.0.1:{port}")
    with TestClient(create_app(settings, None)) as app:
        rt: Runtime = app.app.state.runtime
        assert app.post("/api/studies", json=STUDY, headers=h).status_code == 201
        app.post("/api/participants", json={"code": "sub-02"}, headers=h)
        s = app.post("/api/sessions", json={"participant": "sub-02", "study": "people"},
                     headers=h).json()  # fmt: skip
        sid, p = s["id"], {"Authorization": f"Bearer {s['participant_token']}"}
        assert (
            app.post("/api/participant/consent", json={"agree": True}, headers=p).status_code == 200
        )
        r = app.post(f"/api/sessions/{sid}/setup/wheel", headers=h,
                     json={"result": {"zero_nm": 0.0, "range_deg": 90}})  # fmt: skip
        assert r.json()["due"]["kind"] == "trial"
        hands.start()

        def state():
            return app.get(f"/api/sessions/{sid}", headers=h).json()

        # 1. pedal start; hands off the wheel: the autonomy drives into the first obstacle and
        #    the study's rule restarts the trial
        t_start = app.post(f"/api/sessions/{sid}/trial/start", json={}, headers=h).json()
        hands.trial = t_start["trial_id"]
        time.sleep(3.0)
        assert state()["phase"] == "running" and rt.supervisor is not None
        hands.pedal = True
        _wait(lambda: state()["phase"] == "idle", 180, "the first attempt to end")
        st = state()
        assert st["last_result"]["ended_by"] == "hit", st
        times = st["last_result"]["times"]
        assert times["ready"] - times["prepare"] >= 2.5, "it waited for the pedal"
        hands.pedal = False
        due = st["due"]
        assert due["kind"] == "trial" and due["attempt"] == 1 and due["position"] == 1

        # 2. the experimenter restarts the next attempt a few seconds in
        t2 = app.post(f"/api/sessions/{sid}/trial/start", json={"start_on": "auto"},
                      headers=h).json()  # fmt: skip
        hands.trial = t2["trial_id"]
        time.sleep(6.0)
        app.post(f"/api/sessions/{sid}/trial/restart", json={"reason": "hands slipped"},
                 headers=h)  # fmt: skip
        _wait(lambda: state()["phase"] == "idle", 60, "the restarted attempt to end")
        st = state()
        assert st["last_result"]["ended_by"] == "restart"
        assert st["due"]["attempt"] == 2 and st["due"]["position"] == 1

        # 3. the next one is aborted: the session ends, its data kept
        t3 = app.post(f"/api/sessions/{sid}/trial/start", json={"start_on": "auto"},
                      headers=h).json()  # fmt: skip
        hands.trial = t3["trial_id"]
        time.sleep(4.0)
        app.post(f"/api/sessions/{sid}/abort", json={"reason": "withdrew"}, headers=h)
        _wait(lambda: state()["phase"] == "idle", 60, "the aborted attempt to end")
        st = state()
        assert st["due"]["kind"] == "done" and st["due"]["reason"] == "aborted"
        attempts = app.get(f"/api/sessions/{sid}/attempts", headers=h).json()
        hands.stop.set()
    assert [(a["state"], a["flags"][:1]) for a in attempts] == [
        ("restarted", ["obstacle-hit"]), ("restarted", ["experimenter"]),
        ("interrupted", ["aborted"])]  # fmt: skip
    for a in attempts:
        log = tmp_path / "lab" / a["log"] / "trial.mcap"
        assert is_finished(log), log
        assert (log.parent / "metrics.json").exists()
        md = read_metadata(log)
        assert md["participant"] == "sub-02" and md["study"] == "people"
        assert md["attempt"] == str(a["attempt"]) and md["condition"] == a["label"]
    assert attempts[0]["metrics"]["obstacles_hit"] >= 1
