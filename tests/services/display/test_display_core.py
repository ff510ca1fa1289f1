"""The display's core: frames at the refresh rate with the hits up to their time, steering only
in trials a person drives, answers for the set on screen, latency from the page's reports, and
the camera and scene it sends."""

from __future__ import annotations

import math

import pytest

from schemas import (
    TOPICS,
    SurveillanceSet,
    TrialConfig,
    VehicleEvent,
    VehicleState,
    decode,
    encode,
    unstamped,
)
from services.display import url
from services.display.camera import Pose, project, vehicle_point
from services.display.core import DisplayCore, steering_allowed
from services.display.params import load
from services.display.scene import build_scene, dash_stations
from world.track import load_track

P = load()


def state(t: float, seq: int, **kw) -> VehicleState:
    st = VehicleState.neutral(**kw)
    st.header = st.header.model_copy(update={"t_sim_s": t, "seq": seq})
    return st


def event(t: float, kind: str = "obstacle_hit", index: int | None = 0) -> VehicleEvent:
    h = unstamped().model_copy(update={"t_sim_s": t})
    return VehicleEvent(header=h, kind=kind, s_m=0.0, x_m=0.0, y_m=0.0, obstacle_index=index)


def core(**cfg_kw) -> DisplayCore:
    cfg = TrialConfig(track="gen:3:450", **cfg_kw)
    return DisplayCore(cfg, P, load_track(cfg.track), steering=steering_allowed(cfg, P))


def test_frames_at_the_refresh_rate_with_hits_up_to_their_time():
    c = core(refresh_hz=2.5)
    frames = []
    for k in range(1, 301):
        t = k * 0.01
        if k == 120:
            c.on_event(event(1.2))
            c.on_event(event(1.25))  # the same obstacle again: one hit
        f = c.on_state(state(t, k, x_m=t), t_origin_ns=k)
        if f is not None:
            frames.append(f)
    assert [round(f["t"], 2) for f in frames] == [0.01, 0.41, 0.81, 1.21, 1.61, 2.01, 2.41, 2.81]
    assert [len(f["hits"]) for f in frames] == [0, 0, 0, 1, 1, 1, 1, 1]
    assert frames[3]["hits"][0]["index"] == 0 and c.frames_sent == 8
    assert [f["n"] for f in frames] == list(range(1, 9))
    # a page joining now gets the picture on screen, not the newest state
    assert c.hello("driver")["frame"]["t"] == pytest.approx(2.81)


def test_a_seek_shows_at_once_and_hits_follow_the_time():
    c = core(refresh_hz=20.0)
    c.set_events([event(5.0, index=1), event(1.0, kind="off_road", index=None)])
    c.on_state(state(0.0, 1), 0)
    assert c.show_now(state(6.0, 600), 0)["hits"][0]["index"] == 1
    assert c.show_now(state(4.0, 400), 0)["hits"] == []


def test_steering_only_when_a_person_drives_in_real_time():
    assert steering_allowed(TrialConfig(driver="human", mode="realtime"), P)
    for cfg in (
        TrialConfig(driver="human", mode="lockstep"),
        TrialConfig(driver="hands-off", mode="realtime"),
        TrialConfig(driver="model", mode="realtime"),
    ):
        assert not steering_allowed(cfg, P)
    off = core(driver="preview", mode="realtime")
    off.on_input(0.0, True, False, None)
    assert off.torque(0.01) is None and off.status(1).steering == "off"
    assert not off.hello("driver")["steering"]["enabled"]

    on = core(driver="human", mode="realtime")
    assert on.hello("driver")["steering"]["enabled"]
    assert not on.hello("observer")["steering"]["enabled"]
    h = on.torque(0.0)
    assert h is not None and h.tau_h_nm == 0.0 and not h.hands_on
    for k in range(1, 30):
        on.on_input(k * 0.01, True, False, None)
        h = on.torque(k * 0.01)
    assert h.hands_on and h.tau_h_nm == pytest.approx(P.steering.key_torque_nm)
    assert on.status(1).steering == "keyboard"
    h.header = h.header.model_copy(update={"source": "display", "seq": 1})
    assert decode(TOPICS["driver/torque"], encode(h)) == h  # the display may publish it
    on.page_gone()
    assert on.torque(0.3).tau_h_nm == 0.0


def test_answers_go_to_the_set_on_screen():
    c = core()
    assert c.answer("danger") is None
    h = unstamped()
    shown = SurveillanceSet(header=h, set_id=7, phase="set", onset_s=1.0, deadline_s=2.5,
                            pace_s=1.5, stimulus_seed=3, difficulty=0.5)  # fmt: skip
    c.on_surveillance_set(shown)
    r = c.answer("danger")
    assert r is not None and (r.set_id, r.answer, r.input) == (7, "danger", "keyboard")
    c.on_surveillance_set(shown.model_copy(update={"phase": "transition"}))
    assert c.answer("clear") is None


def test_status_from_the_page_reports():
    c = core(refresh_hz=20.0)
    assert c.status(0).latency_p50_ms is None and not c.status(0).header.valid
    for k in range(1, 101):
        c.on_state(state(k * 0.05, k), t_origin_ns=k * 50_000_000)
        # drawn 8 ms after it arrived, reported 2 ms after the draw
        c.on_drawn(k * 50_000_000 + 10_000_000, k, since_draw_ms=2.0, since_present_ms=0.5)
    c.on_ready("ANGLE (SwiftShader)", "road")
    c.on_page_status(19.9, 100, 99, True, 60.0)
    st = c.status(2)
    assert st.latency_p50_ms == pytest.approx(8.0) and st.latency_p95_ms == pytest.approx(8.0)
    assert (st.clients, st.frames_sent, st.frames_drawn, st.achieved_hz) == (2, 100, 100, 19.9)
    assert st.renderer.startswith("ANGLE") and st.header.valid
    assert c.latencies_ms("presented")[0] == pytest.approx(9.5)
    c.on_drawn(0, 10_000, 1.0, 1.0)  # unknown frame: ignored
    c.page_gone()
    assert c.status(0).renderer == "" and c.status(0).achieved_hz == 0.0


def test_the_surveillance_page_is_embedded_only_when_the_task_runs():
    assert core().hello("driver")["surveillance"]["url"] == ""
    c = DisplayCore(TrialConfig(track="gen:3:450", urgency="high"), P, load_track("gen:3:450"),
                    surveillance_url="http://127.0.0.1:8765/",
                    surveillance_keys={"danger": ["d"], "clear": ["c"]})  # fmt: skip
    s = c.hello("driver")["surveillance"]
    assert s == {"url": "http://127.0.0.1:8765/", "danger": ["d"], "clear": ["c"]}


def test_url_from_config():
    assert url() == f"http://{P.server.host}:{P.server.port}/"
    assert url("::1", 9) == "http://[::1]:9/"


# -- camera and scene ----------------------------------------------------------------------------

W, H = 1280, 720


def test_projection_centre_horizon_and_sides():
    cam = P.camera
    pose = Pose(0.0, 0.0, 0.0)
    far_ahead = project([(1e4, 0.0, cam.eye_height_m)], pose, cam, W, H)[0]
    assert far_ahead is not None and far_ahead[0] == pytest.approx(W / 2)
    # the horizon sits above the centre by the tilt
    f = (H / 2) / math.tan(2 * math.atan(math.tan(math.radians(cam.horizontal_fov_deg) / 2)
                                       / (W / H)) / 2)  # fmt: skip
    assert far_ahead[1] == pytest.approx(H / 2 - f * math.tan(math.radians(cam.tilt_down_deg)))
    left, right = project([(20.0, 2.0, 0.0), (20.0, -2.0, 0.0)], pose, cam, W, H)
    assert left[0] < W / 2 < right[0] and left[1] == pytest.approx(right[1]) and left[1] > H / 2
    assert project([(-5.0, 0.0, 0.0)], pose, cam, W, H) == [None]  # behind
    # the same scene seen from 1 m to the left moves right on screen
    moved = project([(20.0, 2.0, 0.0)], Pose(0.0, 1.0, 0.0), cam, W, H)[0]
    assert moved[0] > left[0]
    # yaw: the vehicle turned left, a point straight ahead of it is in the middle again
    yawed = Pose(3.0, 4.0, 0.7)
    ahead = vehicle_point(yawed, cam, 50.0, 0.0, 0.0)
    assert project([ahead], yawed, cam, W, H)[0][0] == pytest.approx(W / 2)


def test_scene_cues_stay_off_the_road_and_are_the_same_every_run():
    tr = load_track("1", True, 4)
    a, b = build_scene(tr, P.scene), build_scene(tr, P.scene)
    assert a == b
    assert len(a["obstacles"]) == 4 and a["half_width_m"] == 10.0
    for x, y, _, _ in a["cues"] + a["tufts"]:
        assert abs(tr.project(x, y)[1]) >= tr.half_width_m
    for x, y, _, _ in a["cues"]:
        assert abs(tr.project(x, y)[1]) >= P.scene.cue_min_offset_m - 0.01  # coordinates in mm
    st = dash_stations(tr, P.scene)
    assert len(st) == len(a["dashes"]) and st[0] == P.scene.centre_dash_m / 2
    assert a["centre"][0][:2] == [0.0, 0.0] and a["centre"][-1][0] == pytest.approx(
        tr.at(tr.length_m)[0], abs=1e-3
    )
