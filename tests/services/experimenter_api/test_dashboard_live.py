"""A real-time session on a real deployment, run from the dashboard in headless Chromium: the
experimenter service as a process with the all-in-one profile (router on a free port, every
service long-lived under its supervisor, the recorder), the simulated participant driving in
real time and pressing the pedal, the participant's survey page answered by clicks and keys.

The experimenter signs in, adds a participant, creates the session and opens the survey page
from its one-time link; measures the wheel; starts the trial and sees the traces and the map
move with the values the bus carries (this test subscribes the same topics and compares each
drawn sample with the message it names); stops the wheel with the emergency stop key and
releases it; restarts the trial; after the next attempt the participant answers the NASA-TLX
(sliders by clicks and arrow keys, then the 15 pairs) and what is stored is what was set; the
experimenter skips the last trial and downloads trials.csv. axe-core checks both pages live.

MASC_DOC_SCREENSHOTS=1 writes docs/img/dashboard.png and docs/img/survey.png from this run."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import threading
import time
from pathlib import Path

import httpx
import pytest
from masc_live_samples import AXE, CHROMIUM, CHROMIUM_ARGS, service
from test_dashboard_browser import axe_check, sign_in

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.config import SETTINGS_ENV
from schemas.survey import SURVEYS

pytestmark = [
    pytest.mark.browser,
    pytest.mark.bus,
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
    pytest.mark.skipif(not AXE.exists(), reason="needs the pages' npm modules (make setup)"),
]

DOC_IMG = Path(__file__).resolve().parents[3] / "docs" / "img"
STUDY = {
    "name": "live",
    "title": "Live view: two short trials",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 25.0,
             "obstacle_count": 3, "speed": "adaptive", "urgency": "low"},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "adaptive", "set": {"consolidation": "adaptive"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["gen:7:800", "gen:8:800"],
    "surveys": ["nasa_tlx"],
    "tlx_pairwise": True,
    "restart": {"on_obstacle_hit": False},
    "training": [],
    "session": {"ssq": {"before": False, "after": False}, "eye_setup": "no"},
}  # fmt: skip
TOPICS = ("vehicle/state", "arbiter/output", "autonomy/speed_limit")


class Recorder(threading.Thread):
    """Every message of the traced topics, by (key, source, seq)."""

    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        self.endpoint = endpoint
        self.got: dict[tuple[str, str, int], object] = {}
        self.stop = threading.Event()
        self.ready = threading.Event()

    def run(self) -> None:
        with open_session(BusArgs(connect=[self.endpoint])) as s:
            inbox = Bus(s, "test", "").inbox(TOPICS, any_trial=True)
            self.ready.set()
            while not self.stop.is_set():
                for r in inbox.poll():
                    h = r.msg.header
                    self.got[(r.key, h.source, h.seq)] = r.msg
                time.sleep(0.01)
            inbox.undeclare()


def wait_state(api: httpx.Client, sid: int, pred, timeout: float, what: str) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = api.get(f"/api/sessions/{sid}").json()
        if pred(st):
            return st
        time.sleep(0.3)
    raise AssertionError(f"timed out waiting for {what}: {st}")


def check_against_bus(samples: list[dict], rec: Recorder) -> int:
    """Each drawn sample's values are those of the bus messages it names."""
    checked = 0
    for s in samples:
        src = s["src"]
        if "vehicle/state" not in src or "arbiter/output" not in src:
            continue
        vs = rec.got.get(("vehicle/state", src["vehicle/state"]["source"],
                          src["vehicle/state"]["seq"]))  # fmt: skip
        ao = rec.got.get(("arbiter/output", src["arbiter/output"]["source"],
                          src["arbiter/output"]["seq"]))  # fmt: skip
        if vs is None or ao is None:
            continue
        assert s["trial"] == vs.header.trial_id
        assert s["t_s"] == pytest.approx(vs.header.t_sim_s, abs=1e-3)
        assert s["x_m"] == pytest.approx(vs.x_m, abs=1e-3)
        assert s["y_m"] == pytest.approx(vs.y_m, abs=1e-3)
        assert s["speed_mps"] == pytest.approx(vs.u_mps, abs=1e-3)
        assert s["beta"] == pytest.approx(ao.beta, abs=1e-4)
        assert s["tau_h_nm"] == pytest.approx(ao.tau_h_nm, abs=1e-4)
        assert s["tau_a_nm"] == pytest.approx(ao.tau_a_nm, abs=1e-4)
        assert s["w"] == pytest.approx(ao.w, abs=1e-4)
        assert s["e"] == pytest.approx(ao.e, abs=1e-4)
        sl_src = src.get("autonomy/speed_limit")
        if sl_src is not None:
            sl = rec.got.get(("autonomy/speed_limit", sl_src["source"], sl_src["seq"]))
            if sl is not None:
                assert s["speed_limit_mps"] == pytest.approx(sl.speed_max_mps, abs=1e-3)
        checked += 1
    return checked


def test_live_session_from_the_dashboard(tmp_path):
    from playwright.sync_api import sync_playwright

    router = free_port()
    ports = {"surveillance": {"page": {"port": free_port()}},
             "display": {"server": {"port": free_port()}},
             "foxglove_bridge": {"port": free_port()}}  # fmt: skip
    env = {SETTINGS_ENV: json.dumps(ports)}
    shots = os.environ.get("MASC_DOC_SCREENSHOTS") == "1"
    img = DOC_IMG if shots else tmp_path
    errors: list[str] = []
    rec = Recorder(f"tcp/127.0.0.1:{router}")
    with (
        service(tmp_path / "lab", free_port(), "--router-port", str(router), env=env) as svc,
        sync_playwright() as pw,
    ):
        rec.start()
        assert rec.ready.wait(30)
        api = httpx.Client(base_url=svc.url, headers={"Authorization": f"Bearer {svc.token}"},
                           timeout=60)  # fmt: skip
        assert api.post("/api/studies", json=STUDY).status_code == 201
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            ctx = browser.new_context(viewport={"width": 1600, "height": 1000},
                                      accept_downloads=True)  # fmt: skip
            dash = ctx.new_page()
            dash.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            dash.on("pageerror", lambda e: errors.append(str(e)))
            sign_in(dash, svc.url, svc.token)
            dash.select_option("#study-select", "live")
            dash.click("#participant-add")
            dash.wait_for_selector("#participants >> text=sub-01")
            dash.select_option("#ns-kind", "simulated")
            dash.select_option("#ns-executor", "realtime")
            dash.click("#session-create")
            dash.wait_for_selector("#session-msg.okmsg")
            dash.wait_for_function("document.getElementById('s-participant').textContent"
                                   " === 'sub-01'")  # fmt: skip
            sid = int(dash.input_value("#session-select"))
            dash.click("#btn-pair")
            dash.wait_for_selector("#pair:not([hidden]) svg")
            surv = ctx.new_page()
            surv.set_viewport_size({"width": 1024, "height": 900})
            surv.on("pageerror", lambda e: errors.append(str(e)))
            surv.goto(dash.get_attribute("#pair-link", "href"))

            # -- consent and demographics on the participant's page
            surv.wait_for_selector("#agree")
            surv.check("#agree")
            surv.keyboard.press("Enter")
            surv.wait_for_selector("#i-age")
            surv.fill("#i-age", "41")
            surv.fill("#i-driving_years", "20")
            surv.click("#submit")
            surv.wait_for_function("window.mascSurvey.view === 'wait'")

            # -- the wheel's set-up, measured from the wheel gateway (the M key)
            dash.wait_for_selector("#setup-due:not([hidden])", timeout=30_000)
            dash.click("body")
            dash.keyboard.press("m")
            dash.wait_for_selector("#setup-results tr >> text=wheel", timeout=60_000)
            assert "ok" in dash.text_content("#setup-results")
            assert "zero_offset_nm" in dash.text_content("#setup-results")

            # -- first attempt: waits for the pedal (the simulated participant presses it)
            dash.wait_for_function("!document.getElementById('btn-start').disabled")
            dash.click("#btn-start")
            dash.wait_for_function("window.mascDashboard.drawn > 60", timeout=180_000)
            first = dash.evaluate("window.mascDashboard.last")
            px0 = dash.evaluate("window.mascDashboard.vehiclePx")
            time.sleep(3.0)
            samples = dash.evaluate("window.mascDashboard.samples")
            last = samples[-1]
            px1 = dash.evaluate("window.mascDashboard.vehiclePx")
            # it drove on (still speeding up from rest: a few metres, not a fixed speed)
            assert last["t_s"] > first["t_s"] + 2.0, (first, last)
            assert last["s_m"] > first["s_m"] + 3.0, (first, last)
            assert px0 is not None and px1 is not None and px0 != px1  # the map moved
            assert dash.evaluate("window.mascDashboard.health.running") is True
            time.sleep(0.5)
            assert check_against_bus(samples, rec) >= 40
            # the readouts are the last sample's values (read in one go: the page draws on)
            shown, now = dash.evaluate("[document.getElementById('r-speed').textContent,"
                                       " window.mascDashboard.last]")  # fmt: skip
            assert shown == f"{now['speed_mps']:.2f}"
            assert dash.text_content("#r-trial") == last["trial"] == "sub-01-t01-a0"
            procs = {p["name"]: p for p in dash.evaluate("window.mascDashboard.health.processes")}
            assert {"vehicle", "arbiter", "wheel_gateway", "recorder"} <= set(procs)
            assert procs["vehicle"]["alive"] and procs["vehicle"]["state"] == "running"
            assert "vehicle" in dash.text_content("#processes")
            violations = axe_check(dash)
            assert violations == [], violations
            if shots:
                time.sleep(6.0)
                dash.evaluate("window.scrollTo(0, 0)")
                dash.screenshot(path=str(img / "dashboard.png"))

            # -- the emergency stop: one key, an alert nobody can miss; released
            dash.click("#live-h")
            dash.keyboard.press("Escape")
            dash.wait_for_selector("#alerts [data-alert=estop]", timeout=5_000)
            assert api.get("/api/health").json()["estop"] is True
            assert dash.get_attribute("#estop", "aria-pressed") == "true"
            dash.click("#estop-release")
            dash.click("#confirm-ok")
            dash.wait_for_selector("#alerts [data-alert=estop]", state="detached", timeout=10_000)
            assert api.get("/api/health").json()["estop"] is False

            # -- restart (confirmed): the attempt is kept, flagged; the same trial runs again
            dash.keyboard.press("r")
            dash.wait_for_selector("#confirm[open]")
            dash.fill("#confirm-reason", "hands slipped")
            dash.click("#confirm-ok")
            st = wait_state(api, sid, lambda s: s["phase"] == "idle", 60, "the restart")
            assert st["last_result"]["ended_by"] == "restart"
            assert st["due"]["kind"] == "trial" and st["due"]["attempt"] == 1
            dash.wait_for_selector("#attempts tbody tr >> text=experimenter")
            dash.select_option("#start-on", "auto")
            dash.keyboard.press("s")
            wait_state(api, sid, lambda s: s["due"]["kind"] == "survey", 180, "the attempt's end")

            # -- the NASA-TLX on the participant's page: sliders by clicks and keys, the pairs
            surv.wait_for_selector("#i-mental", timeout=10_000)
            set_by_page = {}
            for i, it in enumerate(SURVEYS["nasa_tlx"].items):
                slider = surv.locator(f"#i-{it.id}")
                slider.scroll_into_view_if_needed()
                box = slider.bounding_box()
                frac = 0.2 + 0.12 * i
                surv.mouse.click(box["x"] + 8 + frac * (box["width"] - 16),
                                 box["y"] + box["height"] / 2)  # fmt: skip
                clicked = int(slider.input_value())
                assert abs(clicked - 100 * frac) <= 7.5, (it.id, clicked, frac)
                for _ in range(i % 3):
                    surv.keyboard.press("ArrowRight")
                set_by_page[it.id] = int(slider.input_value())
                assert set_by_page[it.id] == min(100, clicked + 5 * (i % 3))
                assert surv.text_content(f"#i-{it.id}-value") == str(set_by_page[it.id])
            if shots:
                surv.evaluate("window.scrollTo(0, 0)")
                surv.screenshot(path=str(img / "survey.png"))
            assert axe_check(surv) == []
            surv.click("#next")
            surv.wait_for_selector("fieldset.pair")
            assert surv.locator("fieldset.pair").count() == 15
            winners = []
            for i in range(15):
                side = i % 2
                surv.click(f"label:has(#pair-{i}-{side})")
                winners.append(surv.get_attribute(f"#pair-{i}-{side}", "value"))
            assert axe_check(surv) == []
            surv.click("#submit")
            surv.wait_for_function("window.mascSurvey.submitted.includes('survey-t01')")
            assert surv.locator("#submit").count() == 0

            # -- skip the last trial (confirmed): the session is done; trials.csv
            dash.wait_for_function("document.body.dataset.due === 'trial'", timeout=20_000)
            dash.keyboard.press("n")
            dash.wait_for_selector("#confirm[open]")
            dash.click("#confirm-ok")
            dash.wait_for_function("document.body.dataset.due === 'done'", timeout=20_000)
            surv.wait_for_function("window.mascSurvey.view === 'done'", timeout=10_000)
            with dash.expect_download() as dl:
                dash.click("#dl-trials")
            rows = list(csv.DictReader(io.StringIO(dl.value.path().read_bytes().decode())))
        finally:
            browser.close()
            rec.stop.set()
    assert len(rows) == 1 and rows[0]["participant"] == "sub-01"
    row = rows[0]
    assert row["attempt"] == "1" and row["log"].endswith("sub-01-t01-a1/trial.mcap")
    for k, v in set_by_page.items():
        assert float(row[f"tlx_{k}"]) == v
    weights = {k: winners.count(k) for k in set_by_page}
    tlx_w = sum(weights[k] * v for k, v in set_by_page.items()) / 15
    assert float(row["tlx_weighted"]) == pytest.approx(tlx_w)
    real = [e for e in errors if "Failed to load resource" not in e]
    assert real == [], real
