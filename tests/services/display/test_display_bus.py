"""The driver display in a real-time trial a person drives: the keyboard in the page reaches the
simulated wheel through the display process and steers the car; the combined page forwards the
surveillance keys; input that stops arriving is zero torque within 100 ms; display/status is in
the trial log."""

from __future__ import annotations

import asyncio
import json
import threading
import time
import urllib.request

import pytest
from masc_display_samples import CHROMIUM_ARGS

from masc.lab.trial import run_realtime
from masc.runtime.bus import free_port
from masc.runtime.config import SETTINGS_ENV
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig
from services.display.params import load

pytestmark = [pytest.mark.bus, pytest.mark.browser, pytest.mark.slow]
P = load()


def series(path, key):
    return [m for _, m, _ in read_log(path, [key])]


def wait_http(url: str, done: threading.Event, timeout_s: float = 90.0) -> None:
    end = time.monotonic() + timeout_s
    while True:
        try:
            urllib.request.urlopen(url, timeout=1).close()
            return
        except OSError:
            assert time.monotonic() < end and not done.is_set(), f"{url} did not come up"
            time.sleep(0.2)


async def frozen_page(url: str, hold_s: float) -> tuple[int, int]:
    """A page that holds J for hold_s, then freezes (stops sending, socket open)."""
    import websockets

    async with websockets.connect(url) as ws:
        await ws.recv()  # hello
        t_first = time.monotonic_ns()
        end = time.monotonic() + hold_s
        while time.monotonic() < end:
            await ws.send(json.dumps({"type": "input", "left": True, "right": False}))
            t_last = time.monotonic_ns()
            await asyncio.sleep(P.steering.heartbeat_s)
        await asyncio.sleep(1.0)  # frozen
        return t_first, t_last


def test_keyboard_steers_the_car_and_stale_input_is_hands_off(tmp_path, chromium_path,
                                                             monkeypatch):  # fmt: skip
    from playwright.sync_api import sync_playwright

    port, surv_port = free_port(), free_port()
    # the surveillance page's port for both processes that need it (the display embeds it)
    monkeypatch.setenv(SETTINGS_ENV, json.dumps({"surveillance": {"page": {"port": surv_port}}}))
    cfg = TrialConfig(trial_id="person", track="gen:3:450", driver="human", autonomy="geometric",
                      obstacles=False, urgency="low", max_time_s=32.0)  # fmt: skip
    args = {"display": ["--port", str(port)], "foxglove_bridge": ["--port", str(free_port())]}
    done, result = threading.Event(), {}

    def trial():
        try:
            result["r"] = run_realtime(cfg, tmp_path, process_args=args)
        finally:
            done.set()

    th = threading.Thread(target=trial)
    th.start()
    url = f"http://127.0.0.1:{port}/"
    errors: list[str] = []
    try:
        wait_http(url, done)
        wait_http(f"http://127.0.0.1:{surv_port}/", done)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
            # a small view: CPU rendering (SwiftShader) must not starve the real-time stack
            page = browser.new_page(viewport={"width": 480, "height": 180})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url + "?layout=combined")
            page.wait_for_selector('body[data-ready="1"][data-steering="on"]', timeout=30_000)
            page.wait_for_function("window.mascDisplay.drawn > 40", timeout=30_000)  # driving
            page.wait_for_timeout(2000)
            t_down = time.monotonic_ns()
            page.keyboard.down("j")  # steer left for a second
            page.wait_for_timeout(1000)
            page.keyboard.up("j")
            t_up = time.monotonic_ns()
            # a surveillance set on the embedded page, answered with the task's own key
            surv = next(f for f in page.frames if f.url.startswith(f"http://127.0.0.1:{surv_port}"))
            surv.wait_for_selector('body[data-screen="set"]', timeout=20_000)
            set_id = int(surv.get_attribute("body", "data-set-id"))
            page.keyboard.press("c")
            surv.wait_for_selector('body[data-screen="white"]', timeout=5_000)
            browser.close()
        # the page is gone; a page that stops talking mid-hold
        t_first, t_last = asyncio.run(frozen_page(f"ws://127.0.0.1:{port}/ws", 1.0))
    finally:
        th.join(120)
    assert "r" in result
    log = tmp_path / "trial.mcap"

    torque = [m for m in series(log, "driver/torque") if m.header.source == "display"]
    held = [m for m in torque if t_down + 0.3e9 < m.header.t_mono_ns < t_up]
    # at full torque, but for the moments a starved browser's input came later than the 80 ms
    # deadline (hands off, then the ramp again): a loaded 2-core machine renders on the CPU
    full = [m for m in held if m.tau_h_nm == pytest.approx(P.steering.key_torque_nm)]
    assert held and len(full) >= 0.85 * len(held), (len(full), len(held))
    assert sum(m.hands_on for m in held) >= 0.85 * len(held)
    # the torque sensor of the simulated wheel reads it (a wheel loop starved of CPU for longer
    # than the input's 50 ms deadline sees hands off for a step: most samples, not all), the
    # wheel turns left, the car follows
    wheel = [w for w in series(log, "wheel/state") if t_down + 0.3e9 < w.header.t_mono_ns < t_up]
    tau = sorted(w.tau_h_nm for w in wheel)
    assert tau[len(tau) // 2] == pytest.approx(P.steering.key_torque_nm, abs=0.1)
    assert sum(t > 1.0 for t in tau) >= 0.8 * len(tau)
    assert max(w.angle_rad for w in wheel) > 0.3
    veh = series(log, "vehicle/state")
    before = [v for v in veh if t_down - 0.5e9 < v.header.t_mono_ns < t_down]
    during = [v for v in veh if t_down < v.header.t_mono_ns < t_up + 1e9]
    assert before and max(v.lateral_error_m for v in during) > before[-1].lateral_error_m + 0.3
    assert max(v.r_radps for v in during) > 0.05  # yawing left

    # the answer from the combined page, as a keyboard answer of the set on screen
    outcomes = [o for o in series(log, "surveillance/outcome") if o.set_id == set_id]
    assert outcomes and outcomes[0].answer == "clear" and outcomes[0].answer_input == "keyboard"
    responses = series(log, "surveillance/response")
    assert any(r.header.source == "display" and r.set_id == set_id for r in responses)

    # input stopped arriving: zero torque within 100 ms of the last message
    assert any(m.tau_h_nm > 0 for m in torque if t_first < m.header.t_mono_ns <= t_last)
    zero = next(m for m in torque if m.header.t_mono_ns > t_last and m.tau_h_nm == 0.0)
    assert (zero.header.t_mono_ns - t_last) / 1e9 <= 0.1
    assert not zero.hands_on

    status = series(log, "display/status")
    assert status and {s.steering for s in status} >= {"keyboard"}
    shown = [s for s in status if s.renderer]
    assert shown and "SwiftShader" in shown[-1].renderer and shown[-1].refresh_hz == 20.0
    assert max(s.achieved_hz for s in shown) > 5.0
    assert errors == [], errors
