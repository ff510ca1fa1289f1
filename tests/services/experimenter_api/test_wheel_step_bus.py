"""The wheel's set-up check with a person: the experimenter service measures the wheel gateway's
`wheel/state` over a real Zenoh router in the session's worker (as it records the pupil
baseline: its progress in the session's state, a second request refused while it measures),
then journals the result. No wheel on the bus, or a torque sensor off zero, fails the step with
the reason, and it stays due."""

from __future__ import annotations

import threading
import time

import pytest
from fastapi.testclient import TestClient

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import WheelState
from services.experimenter_api.main import create_app
from services.experimenter_api.settings import Settings

H = {"Authorization": "Bearer exp-token"}
STUDY = {
    "name": "wheel",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 10.0},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "adaptive", "set": {"consolidation": "adaptive"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["1", "2"],
    "training": [],
    "session": {"ssq": {"before": False, "after": False}, "demographics": False,
                "wheel_setup": True, "eye_setup": "no"},
}  # fmt: skip


class Wheel(threading.Thread):
    """The wheel gateway's states at 100 Hz, hands off: the torque sensor reads `tau_nm`."""

    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        self.endpoint = endpoint
        self.stop = threading.Event()
        self.tau_nm = 0.004

    def run(self) -> None:
        with open_session(BusArgs(connect=[self.endpoint])) as s:
            bus = Bus(s, "wheel_gateway", "")
            while not self.stop.is_set():
                bus.publish("wheel/state", WheelState.neutral(tau_h_nm=self.tau_nm), 0.0)
                time.sleep(0.01)
            bus.close()


def _until_idle(app, sid: int, timeout_s: float = 30.0) -> tuple[dict, list[dict]]:
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = app.get(f"/api/sessions/{sid}", headers=H).json()
        seen.append(st)
        if st["phase"] == "idle":
            return st, seen
        time.sleep(0.1)
    raise AssertionError("the measurement did not end")


def _measure(app, sid: int) -> tuple[dict, list[dict]]:
    r = app.post(f"/api/sessions/{sid}/setup/wheel", json={"measure": True}, headers=H)
    assert r.status_code == 200, r.json()
    assert r.json()["setup"] == {"step": "wheel", "measuring": True}
    assert r.json()["phase"] == "measuring"
    return _until_idle(app, sid)


@pytest.mark.bus
def test_the_wheel_check_is_measured_in_the_background(tmp_path, router):
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token",
                        connect=[router])  # fmt: skip
    wheel = Wheel(router)
    with TestClient(create_app(settings)) as app:  # its runtime on the router, no deployment
        assert app.post("/api/studies", json=STUDY, headers=H).status_code == 201
        app.post("/api/participants", json={}, headers=H)
        s = app.post("/api/sessions", json={"participant": "sub-01", "study": "wheel",
                                            "executor": "realtime"}, headers=H).json()  # fmt: skip
        sid, p = s["id"], {"Authorization": f"Bearer {s['participant_token']}"}
        assert (
            app.post("/api/participant/consent", json={"agree": True}, headers=p).status_code == 200
        )
        assert app.get(f"/api/sessions/{sid}", headers=H).json()["due"]["step"] == "wheel"

        # 1. no wheel on the bus: the step fails with the reason and stays due
        r = app.post(f"/api/sessions/{sid}/setup/wheel", json={"measure": True}, headers=H)
        assert r.json()["setup"] == {"step": "wheel", "measuring": True}
        again = app.post(f"/api/sessions/{sid}/setup/wheel", json={"measure": True}, headers=H)
        assert again.status_code == 409, "a second measurement while one runs"
        st, _ = _until_idle(app, sid)
        assert st["due"]["step"] == "wheel" and not st["setup"]["wheel"]["ok"]
        assert "is the wheel up?" in st["setup"]["wheel"]["error"]
        assert "wheel not passed" in st["error"]

        # 2. a torque sensor 0.2 Nm off zero: measured, failed, still due
        wheel.tau_nm = 0.2
        wheel.start()
        time.sleep(0.5)
        st, seen = _measure(app, sid)
        res = st["setup"]["wheel"]
        assert not res["ok"] and res["zero_offset_nm"] == pytest.approx(0.2)
        assert st["due"]["step"] == "wheel"
        progress = [x["measuring"] for x in seen if x["measuring"].get("readings") is not None]
        assert progress and all(m["step"] == "wheel" and m["seconds"] == 4.0 for m in progress)
        counts = [m["readings"] for m in progress]
        assert counts == sorted(counts) and counts[-1] > 100, counts

        # 3. zeroed: passed, journaled, the session goes on to its first trial
        wheel.tau_nm = 0.004
        time.sleep(0.2)
        st, _ = _measure(app, sid)
        wheel.stop.set()
        res = st["setup"]["wheel"]
        assert res["ok"], res
        assert res["zero_offset_nm"] == pytest.approx(0.004, abs=1e-6)
        assert abs(res["drift_nm"]) < 1e-6 and res["readings"] > 300
        assert res["backend"] == "sim" and res["range_deg"] == 90.0
        assert st["due"]["kind"] == "trial" and st["measuring"] == {}
