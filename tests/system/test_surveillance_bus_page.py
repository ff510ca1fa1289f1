"""The surveillance screen over the bus in a real-time trial: the page process gets the sets from
`surveillance/set`, a keyboard answer in headless Chromium reaches the task as
`surveillance/response`, and the trial log scores it."""

import threading
import time
import urllib.request

import pytest

from masc.lab.trial import run_realtime
from masc.runtime.bus import free_port
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig

pytestmark = [pytest.mark.bus, pytest.mark.browser, pytest.mark.slow]

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip


def test_keyboard_answer_travels_over_the_bus(tmp_path, chromium_path):
    from playwright.sync_api import sync_playwright

    port = free_port()
    cfg = TrialConfig(trial_id="page", track="gen:3:450", driver="preview", autonomy="geometric",
                      obstacles=False, urgency="low", max_time_s=40.0)  # fmt: skip
    result = {}
    th = threading.Thread(target=lambda: result.update(r=run_realtime(
        cfg, tmp_path, process_args={"surveillance_page": ["--port", str(port)]})))  # fmt: skip
    th.start()
    url = f"http://127.0.0.1:{port}/"
    errors: list[str] = []
    try:
        end = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(url, timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < end, "page process did not come up"
                time.sleep(0.2)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium_path, args=ARGS)
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_selector('body[data-screen="set"]', timeout=30_000)
            set_id = int(page.get_attribute("body", "data-set-id"))
            page.keyboard.press("c")
            page.wait_for_selector('body[data-screen="white"]', timeout=8_000)
            browser.close()
    finally:
        th.join(120)
    assert "r" in result
    outcomes = [m for k, m, _ in read_log(tmp_path / "trial.mcap") if k == "surveillance/outcome"]
    mine = [o for o in outcomes if o.set_id == set_id]
    assert mine and mine[0].answer == "clear" and mine[0].answer_input == "keyboard"
    assert not mine[0].timed_out
    assert result["r"].metrics["detection_accuracy_pct"] is not None
    assert errors == [], errors
