"""The pupil baseline step on the dashboard, in headless Chromium: the experimenter service as a
process of its own on a real router, an eye-tracker host publishing `eyes/gaze`. The step's
text and its Record button are shown, the recording's progress is drawn while it runs, the
result lands in the set-up table and the session moves on to its first trial."""

from __future__ import annotations

import shutil

import httpx
import pytest
from masc_live_samples import AXE, CHROMIUM, CHROMIUM_ARGS, service
from test_dashboard_browser import axe_check, sign_in
from test_pupil_step_bus import STUDY, Tracker

from masc.runtime.bus import free_port

pytestmark = [
    pytest.mark.browser,
    pytest.mark.bus,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
    pytest.mark.skipif(not AXE.exists(), reason="needs the pages' npm modules (make setup)"),
]


def test_pupil_step_on_the_dashboard(tmp_path, router):
    from playwright.sync_api import sync_playwright

    study = {**STUDY, "session": {**STUDY["session"], "pupil_baseline_s": 3.0}}
    tracker = Tracker(router)
    tracker.start()
    errors: list[str] = []
    try:
        with (
            service(tmp_path / "lab", free_port(), "--profile", "", "--connect", router) as svc,
            sync_playwright() as pw,
        ):
            api = httpx.Client(base_url=svc.url, headers={"Authorization": f"Bearer {svc.token}"},
                               timeout=60)  # fmt: skip
            assert api.post("/api/studies", json=study).status_code == 201
            api.post("/api/participants", json={})
            s = api.post("/api/sessions", json={"participant": "sub-01", "study": "eyes",
                                                "executor": "realtime"}).json()  # fmt: skip
            ptok = {"Authorization": f"Bearer {s['participant_token']}"}
            httpx.post(svc.url + "/api/participant/consent", json={"agree": True}, headers=ptok)
            api.post(f"/api/sessions/{s['id']}/setup/eye_calibration", json={"ok": True})

            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            sign_in(page, svc.url, svc.token)
            page.select_option("#session-select", str(s["id"]))
            page.wait_for_selector("#setup-due:not([hidden])")
            assert "looks at the road" in page.text_content("#setup-text")
            assert "2 × 3 s" in page.text_content("#setup-text")
            assert page.text_content("#btn-measure").startswith("Record the pupil baseline")
            page.click("#btn-measure")
            page.wait_for_function("document.getElementById('setup-progress')"
                                   ".textContent.startsWith('Recording 1 of 2')")  # fmt: skip
            assert page.is_disabled("#btn-measure") and page.is_disabled("#btn-setup-done")
            page.screenshot(path=str(tmp_path / "pupil-recording.png"))
            page.wait_for_function("document.body.dataset.due === 'trial'", timeout=30_000)
            row = page.locator("#setup-results tr", has_text="pupil baseline")
            assert "ok" in row.text_content()
            assert "left_mm 4.000" in row.text_content() and "right_mm 4.400" in row.text_content()
            assert "valid" in row.text_content()
            page.screenshot(path=str(tmp_path / "pupil-done.png"), full_page=True)
            assert axe_check(page) == []
            browser.close()
    finally:
        tracker.stop.set()
    # the sign-in's deliberate wrong token is the one refused request
    assert [e for e in errors if "403" not in e] == []
