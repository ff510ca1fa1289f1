"""The surveillance page in headless Chromium: a set appears, a key answers, the white screen
follows, a time-out also ends in white, and the page logs no console errors."""

from __future__ import annotations

import io
import os
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import schemas
from services.surveillance.page import create_app, make_server
from services.surveillance.sources import InProcessSource

CHROMIUM = "/usr/bin/chromium"
#: MASC_DOC_SCREENSHOTS=1 refreshes the screenshot in the docs; otherwise it goes to tmp_path.
DOC_IMG = Path(__file__).resolve().parents[3] / "docs" / "img" / "surveillance.png"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--autoplay-policy=no-user-gesture-required",  # as in the lab kiosk: the alert tone plays
]
# The published low pace (6.5 s); a longer white screen gives its screenshot time on a loaded
# machine.
OVERRIDES = {"transition_s": 2.0, "first_set_delay_s": 0.5}

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def served():
    cfg = schemas.TrialConfig(urgency="low", max_time_s=120.0, seed=5, trial_id="browser")
    src = InProcessSource(cfg, OVERRIDES, schedule_by="time", start_on="connect")
    app = create_app(src, OVERRIDES)
    port = free_port()
    server = make_server(app, "127.0.0.1", port)
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    deadline = time.monotonic() + 20.0
    while not server.started:
        assert time.monotonic() < deadline, "page server did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", src
    app.state.close_streams()
    server.should_exit = True
    th.join(timeout=10.0)


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)


def wait_for(pred, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_page_shows_sets_takes_keys_and_goes_white(served, tmp_path):
    from playwright.sync_api import sync_playwright

    shot_path = DOC_IMG if os.environ.get("MASC_DOC_SCREENSHOTS") == "1" else tmp_path / "s.png"
    url, src = served
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)

            # A set appears, with its alert; the keyboard answers it and the screen goes white.
            page.wait_for_selector('body[data-screen="set"]', timeout=20_000)
            set_id = int(page.get_attribute("body", "data-set-id"))
            assert int(page.get_attribute("body", "data-alerts")) >= 1
            page.keyboard.press("ArrowRight")
            page.wait_for_selector('body[data-screen="white"]', timeout=5_000)
            white = pixels(page.screenshot())
            assert white.mean() > 252.0 and white.std() < 3.0, "the transition is not white"
            wait_for(lambda: len(src.outcomes) >= 1, 10.0, "the answer's outcome")
            first = src.outcomes[0]
            assert first.set_id == set_id and first.answer == "danger", first
            assert first.answer_input == "keyboard" and not first.timed_out
            assert first.response_time_s is not None and first.response_time_s < first.pace_s

            # The next set comes with a new alert; its image fills the grid.
            next_set = "document.body.dataset.screen === 'set' && +document.body.dataset.setId > "
            page.wait_for_function(next_set + str(set_id), timeout=15_000)
            second_id = int(page.get_attribute("body", "data-set-id"))
            assert int(page.get_attribute("body", "data-alerts")) >= 2
            page.wait_for_selector("#flash:not(.on)", state="attached", timeout=5_000)
            shot = page.screenshot()
            assert page.get_attribute("body", "data-screen") == "set", "set ended mid-screenshot"
            img = pixels(shot)
            box = page.locator("#grid").bounding_box()
            assert box is not None and box["width"] > 600 and box["height"] > 450
            grid = img[int(box["y"]) : int(box["y"] + box["height"]),
                       int(box["x"]) : int(box["x"] + box["width"])]  # fmt: skip
            assert grid.std() > 20.0, "the image set looks blank"
            assert len(np.unique(grid.reshape(-1, 3).astype(int) // 16, axis=0)) > 100
            assert grid.mean() < 200.0
            shot_path.parent.mkdir(parents=True, exist_ok=True)
            shot_path.write_bytes(shot)

            # Left unanswered, it times out into the white screen.
            page.wait_for_selector('body[data-screen="white"]', timeout=15_000)
            assert pixels(page.screenshot()).mean() > 252.0
            wait_for(lambda: len(src.outcomes) >= 2, 10.0, "the time-out's outcome")
            second = src.outcomes[1]
            assert second.set_id == second_id and second.timed_out and not second.correct
        finally:
            browser.close()
    assert errors == [], f"console errors: {errors}"
