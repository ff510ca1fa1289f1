"""The wheel's set-up check on the dashboard, in headless Chromium: the experimenter service as a
process of its own on a real router, the wheel gateway's states on the bus. The step's text and
its Measure button are shown, the measurement's progress (elapsed time, readings) is drawn while
it runs, the result lands in the set-up table and the session moves on to its first trial."""

from __future__ import annotations

import shutil

import httpx
import pytest
from masc_live_samples import AXE, CHROMIUM, CHROMIUM_ARGS, service
from test_dashboard_browser import axe_check, sign_in
from test_wheel_step_bus import STUDY, Wheel

from masc.runtime.bus import free_port

pytestmark = [
    pytest.mark.browser,
    pytest.mark.bus,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
    pytest.mark.skipif(not AXE.exists(), reason="needs the pages' npm modules (make setup)"),
]


def test_wheel_step_on_the_dashboard(tmp_path, router):
    from playwright.sync_api import sync_playwright

    wheel = Wheel(router)
    wheel.start()
    errors: list[str] = []
    try:
        with (
            service(tmp_path / "lab", free_port(), "--profile", "", "--connect", router) as svc,
            sync_playwright() as pw,
        ):
            api = httpx.Client(base_url=svc.url, headers={"Authorization": f"Bearer {svc.token}"},
                               timeout=60)  # fmt: skip
            assert api.post("/api/studies", json=STUDY).status_code == 201
            api.post("/api/participants", json={})
            s = api.post("/api/sessions", json={"participant": "sub-01", "study": "wheel",
                                                "executor": "realtime"}).json()  # fmt: skip
            ptok = {"Authorization": f"Bearer {s['participant_token']}"}
            httpx.post(svc.url + "/api/participant/consent", json={"agree": True}, headers=ptok)

            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            sign_in(page, svc.url, svc.token)
            page.select_option("#session-select", str(s["id"]))
            page.wait_for_selector("#setup-due:not([hidden])")
            assert "Hands off the wheel" in page.text_content("#setup-text")
            assert page.text_content("#btn-measure").startswith("Measure the wheel")
            page.click("body")
            page.keyboard.press("m")
            page.wait_for_function("document.getElementById('setup-progress')"
                                   ".textContent.startsWith('Measuring the wheel')")  # fmt: skip
            assert page.is_disabled("#btn-measure") and page.is_disabled("#btn-setup-done")
            assert "readings" in page.text_content("#setup-progress")
            page.screenshot(path=str(tmp_path / "wheel-measuring.png"))
            page.wait_for_function("document.body.dataset.due === 'trial'", timeout=30_000)
            row = page.locator("#setup-results tr", has_text="wheel")
            assert "ok" in row.text_content() and "zero_offset_nm 0.004" in row.text_content()
            assert page.is_hidden("#setup-due")
            # the "measuring" line went with the measurement
            page.wait_for_function("document.getElementById('control-msg').textContent === ''")
            page.screenshot(path=str(tmp_path / "wheel-done.png"), full_page=True)
            assert axe_check(page) == []
            browser.close()
    finally:
        wheel.stop.set()
    # the sign-in's deliberate wrong token is the one refused request
    assert [e for e in errors if "403" not in e] == []
