"""The display's web face without a browser: the WebSocket hello and frames, page reports,
junk refused, the replay's play, pause and seek (Starlette's test client)."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

from schemas import TrialConfig, VehicleState
from services.display.core import DisplayCore
from services.display.params import load
from services.display.replay import Playback, Replay, load_trial
from services.display.server import Engine, create_app
from world.track import load_track

P = load()


def state(t: float, seq: int) -> VehicleState:
    st = VehicleState.neutral(x_m=t * 10.0, s_m=t * 10.0, u_mps=10.0)
    st.header = st.header.model_copy(update={"t_sim_s": t, "seq": seq})
    return st


def engine(**cfg) -> Engine:
    c = TrialConfig(track="gen:3:450", **cfg)
    return Engine(DisplayCore(c, P, load_track(c.track), steering=True))


def receive(ws, kind: str) -> dict:
    for _ in range(50):
        m = json.loads(ws.receive_text())
        if m["type"] == kind:
            return m
    raise AssertionError(f"no {kind} message")


def test_hello_frames_reports_and_junk():
    eng = engine(refresh_hz=20.0)
    with TestClient(create_app(eng)) as client:
        assert "importmap" in client.get("/").text
        assert client.get("/vendor/three/three.module.js").status_code == 200
        assert client.get("/vendor/three/three.core.js").status_code == 200
        with client.websocket_connect("/ws?role=driver") as ws:
            hello = receive(ws, "hello")
            assert hello["refresh_hz"] == 20.0 and hello["mode"] == "live"
            assert hello["scene"]["half_width_m"] == 10.0 and hello["frame"] is None
            assert hello["steering"]["left_keys"] == P.steering.left_keys
            with eng.lock:
                frame = eng.core.on_state(state(0.0, 1), time.monotonic_ns())
            eng.hub.broadcast(frame)
            got = receive(ws, "frame")
            assert (got["n"], got["seq"], got["t"]) == (1, 1, 0.0)
            ws.send_text(json.dumps({"type": "ready", "renderer": "test GL", "theme": "road",
                                     "width_px": 640, "height_px": 360}))  # fmt: skip
            ws.send_text(json.dumps({"type": "drawn", "n": 1, "since_draw_ms": 0.0,
                                     "since_present_ms": 0.0}))  # fmt: skip
            ws.send_text(json.dumps({"type": "input", "left": True, "right": False}))
            for junk in ('{"type": "input", "left": "yes", "right": false}', "[]", "x" * 5000,
                         '{"type": "status", "achieved_hz": NaN}', '{"type": "nope"}'):  # fmt: skip
                ws.send_text(junk)
            ws.send_text(json.dumps({"type": "status", "achieved_hz": 19.5, "frames_drawn": 1,
                                     "frames_presented": 1, "visible": True,
                                     "animation_hz": 60.0}))  # fmt: skip
            deadline = time.monotonic() + 5
            while client.get("/stats").json()["status"]["achieved_hz"] != 19.5:
                assert time.monotonic() < deadline
                time.sleep(0.02)
            stats = client.get("/stats").json()
            assert stats["rejected"] == 5
            assert stats["status"]["renderer"] == "test GL" and stats["status"]["clients"] == 1
            assert stats["frames"][0]["drawn_ns"] is not None
            # the input reaches the steering (fresh for its 80 ms)
            ws.send_text(json.dumps({"type": "input", "left": True, "right": False}))
            deadline = time.monotonic() + 5
            while True:
                with eng.lock:
                    if eng.core.steer.fresh(time.monotonic()):
                        break
                assert time.monotonic() < deadline
                time.sleep(0.005)
            # an observer page neither steers nor reports
            with client.websocket_connect("/ws?role=observer") as obs:
                assert not receive(obs, "hello")["steering"]["enabled"]
                obs.send_text(json.dumps({"type": "status", "achieved_hz": 1.0, "frames_drawn": 1,
                                          "frames_presented": 1, "visible": True,
                                          "animation_hz": 60.0}))  # fmt: skip
                time.sleep(0.2)
                assert client.get("/stats").json()["status"]["achieved_hz"] == 19.5
        # the driver page left: its figures are gone, hands off
        deadline = time.monotonic() + 5
        while client.get("/stats").json()["status"]["renderer"]:
            assert time.monotonic() < deadline
            time.sleep(0.02)
        assert client.get("/replay").status_code == 404
        assert client.post("/replay/play").status_code == 404
        # another site's page may not connect (browsers send its Origin); this server's may
        from starlette.websockets import WebSocketDisconnect

        evil = {"origin": "http://evil.example"}
        with (
            pytest.raises(WebSocketDisconnect) as refused,
            client.websocket_connect("/ws", headers=evil) as ws,
        ):
            ws.receive_text()
        assert refused.value.code == 1008
        with client.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:
            assert receive(ws, "hello")["type"] == "hello"


def test_replay_play_pause_seek(tmp_path):
    eng = engine(refresh_hz=2.5)
    states = [state(k * 0.01, k) for k in range(0, 1001)]
    rep = Replay(eng, states)
    eng.replay = rep.command
    with TestClient(create_app(eng)) as client, client.websocket_connect("/ws") as ws:
        assert receive(ws, "hello")["replay"]["t_end_s"] == pytest.approx(10.0)
        r = client.post("/replay/seek", params={"t_s": 5.0}).json()
        assert r["t_s"] == 5.0 and not r["playing"]
        f = receive(ws, "frame")
        assert f["t"] == pytest.approx(5.0)
        assert client.post("/replay/seek").status_code == 422
        assert client.post("/replay/rewind").status_code == 422
        ws.send_text(json.dumps({"type": "replay", "command": "seek", "t_s": 2.0}))
        assert receive(ws, "frame")["t"] == pytest.approx(2.0)


def test_playback_clock():
    pb = Playback(0.0, 10.0, speed=2.0)
    assert pb.position(100.0) == 0.0
    pb.play(100.0)
    assert pb.position(101.5) == 3.0
    pb.pause(101.5)
    assert pb.position(200.0) == 3.0
    assert pb.seek(20.0, 200.0) == 10.0 and pb.seek(-1.0, 200.0) == 0.0
    pb.seek(10.0, 200.0)
    pb.play(201.0)  # at the end: from the start again
    assert pb.position(201.0) == 0.0 and pb.position(300.0) == 10.0
    with pytest.raises(ValueError):
        Playback(0.0, 1.0, speed=0.0)


def test_load_trial_refuses_what_is_no_trial(tmp_path):
    from masc.runtime.mcaplog import TrialLogWriter

    with TrialLogWriter(tmp_path / "empty.mcap", {"trial_id": "x"}):
        pass
    with pytest.raises(ValueError, match="no trial metadata"):
        load_trial(tmp_path / "empty.mcap")
