"""The picture changes at the trial's refresh rate in a real browser: 2.5 Hz and 20 Hz within
5 %, counted as distinct presented frames over more than 20 s of a replayed trial, on the same
frame instants as the simulated participant's display model for the same state stream; and the
obstacle-hit alert shows when the vehicle hits an obstacle (both themes).

Replayed streams keep CPU rendering (SwiftShader) from starving a real-time stack; every figure
printed names the renderer."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from masc_display_samples import CHROMIUM, CHROMIUM_ARGS, get, pixels, post, replay_server

from masc.lab.trial import run_inprocess
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig, VehicleEvent, VehicleState
from services.display.camera import Pose, project
from services.display.params import load
from services.participant.perception import DisplayView
from world.track import load_track

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
]
P = load()
#: a small view: SwiftShader draws on the CPU (2 shared cores); the refresh model does not
#: depend on the size, the renderer's throughput does
W, H = 480, 270


def trial_log(tmp_path_factory, name: str, **kw) -> object:
    cfg = TrialConfig(trial_id=name, track="gen:3:450", autonomy="geometric", **kw)
    out = tmp_path_factory.mktemp(name)
    run_inprocess(cfg, out)
    return out / "trial.mcap"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    return {
        hz: trial_log(
            tmp_path_factory,
            f"rate{hz:g}",
            driver="preview",
            obstacles=False,
            refresh_hz=hz,
            max_time_s=24.0,
        )
        for hz in (2.5, 20.0)
    }


def participant_frame_times(log, refresh_hz: float) -> list[float]:
    view, out = DisplayView(refresh_hz), []
    for _, st, _ in read_log(log, ["vehicle/state"]):
        assert isinstance(st, VehicleState)
        view.display(st.header.t_sim_s, st)
        if view.frame is not None and (not out or view.frame.t_s != out[-1]):
            out.append(view.frame.t_s)
    return out


def open_page(pw, url: str, errors: list[str]):
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
    page = browser.new_page(viewport={"width": W, "height": H})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_selector('body[data-ready="1"]', timeout=30_000)
    return browser, page


@pytest.mark.parametrize("refresh_hz", [2.5, 20.0])
def test_picture_changes_at_the_refresh_rate_on_the_participant_models_frames(logs, refresh_hz):
    from playwright.sync_api import sync_playwright

    log = logs[refresh_hz]
    errors: list[str] = []
    with replay_server(log, "--paused") as (url, _), sync_playwright() as pw:
        browser, page = open_page(pw, url, errors)
        try:
            post(url + "replay/play")
            page.wait_for_function("document.body.dataset.playing === '0'", timeout=60_000)
            # a status report after the last frame
            page.wait_for_timeout(int((P.status.period_s + 0.3) * 1000))
            frames = page.evaluate("window.mascDisplay.frames")
            renderer = page.evaluate("window.mascDisplay.renderer")
            stats = get(url + "stats")
        finally:
            browser.close()
    # distinct frames drawn (the first was drawn on load, before the replay started playing),
    # and of them those an animation frame presented (a CPU renderer on a loaded machine may
    # present two draws in one monitor refresh)
    drawn = frames[1:]
    t_drawn = np.array([f["drawn_ms"] for f in drawn]) / 1000.0
    span = t_drawn[-1] - t_drawn[0]
    rate = (len(drawn) - 1) / span
    shown = [f for f in drawn if f["presented_ms"] is not None]
    print(f"\nrefresh {refresh_hz:g} Hz: {rate:.3f} Hz drawn over {span:.1f} s ({len(drawn)} "
          f"frames, {len(shown)} presented); renderer {renderer}")  # fmt: skip
    assert span >= 20.0
    assert len({f["n"] for f in drawn}) == len(drawn)  # distinct pictures
    assert rate == pytest.approx(refresh_hz, rel=0.05)
    assert len(shown) >= 0.9 * len(drawn)
    # the server sent exactly the participant model's frames of the same stream; the page drew
    # them on the same instants (a CPU renderer may drop one that arrives while two wait)
    model = participant_frame_times(log, refresh_hz)
    st = stats["status"]
    assert st["frames_sent"] == len(model)
    drawn_t = [f["t_sim"] for f in frames]
    assert set(drawn_t) <= set(model) and drawn_t == sorted(drawn_t)
    assert len(drawn_t) >= 0.97 * len(model), (len(drawn_t), len(model))
    assert [f["n"] for f in frames] == [model.index(t) + 1 for t in drawn_t]
    # and the page told the server what it measured
    assert st["renderer"] == renderer and st["frames_drawn"] == len(frames)
    assert st["achieved_hz"] == pytest.approx(refresh_hz, rel=0.1)
    assert errors == [], errors


@pytest.fixture(scope="module")
def hit_log(tmp_path_factory):
    # hands off, autonomy on the centre line: it drives into the obstacle
    log = trial_log(tmp_path_factory, "hit", driver="hands-off", obstacles=True,
                    obstacle_count=1, max_time_s=30.0)  # fmt: skip
    hits = [m for k, m, _ in read_log(log, ["vehicle/event"])
            if isinstance(m, VehicleEvent) and m.kind == "obstacle_hit"]  # fmt: skip
    assert hits, "the scenario must hit the obstacle"
    return log, hits[0].header.t_sim_s


@pytest.mark.parametrize("theme", ["road", "offroad"])
def test_hit_alert_shows_when_an_obstacle_is_hit(hit_log, theme, tmp_path):
    from playwright.sync_api import sync_playwright

    log, t_hit = hit_log
    errors: list[str] = []
    with replay_server(log, "--paused", "--theme", theme) as (url, _), sync_playwright() as pw:
        browser, page = open_page(pw, url, errors)
        try:
            n = page.evaluate("window.mascDisplay.drawn")
            post(url + "replay/seek", f"t_s={t_hit - 2.0}")
            page.wait_for_function(f"window.mascDisplay.drawn > {n}")
            assert page.get_attribute("body", "data-alert") == "0"
            before = pixels(page.screenshot())
            post(url + "replay/play")
            page.wait_for_selector('body[data-alert="1"]', timeout=10_000)
            post(url + "replay/pause")
            # the picture a tenth of a second after the hit
            n = page.evaluate("window.mascDisplay.drawn")
            post(url + "replay/seek", f"t_s={t_hit + 0.1}")
            page.wait_for_function(f"window.mascDisplay.drawn > {n}")
            page.wait_for_function("window.mascDisplay.presented >= window.mascDisplay.drawn")
            png = page.screenshot()
            (tmp_path / f"hit-{theme}.png").write_bytes(png)
            shot = pixels(png)
            assert page.get_attribute("body", "data-hits") == "1"
            # the alert lasts its time, then goes
            post(url + "replay/play")
            page.wait_for_selector('body[data-alert="0"]', timeout=(P.alert.hit_alert_s + 3) * 1000)
            assert page.get_attribute("body", "data-hits") == "1"
        finally:
            browser.close()
    # a red frame around the whole view
    red = lambda a: (a[..., 0] > 200) & (a[..., 1] < 40) & (a[..., 2] < 40)  # noqa: E731
    # (the replay bar covers the bottom edge)
    edges = (shot[:12], shot[:-60, :12], shot[:-60, -12:])
    border = np.concatenate([e.reshape(-1, 3) for e in edges])
    assert red(border).mean() > 0.95
    assert red(before).mean() < 0.01
    if theme == "offroad":
        # the barrel bursts: fire above the bonnet (orange under the alert's red tint; the
        # yellow hook is greener)
        def fire(a):
            return (a[..., 0] > 200) & (a[..., 1] > 80) & (a[..., 1] < 140) & (a[..., 2] < 70)

        upper = slice(30, H * 2 // 3)
        assert fire(shot[upper, 30:-30]).sum() > fire(before[upper, 30:-30]).sum() + 100
    assert errors == [], errors


def test_camera_model_puts_the_centre_line_ahead_in_the_middle():
    """A guard for the pixel tests: the centre line ahead is in the lower half, centred."""
    tr = load_track("gen:3:450")
    x, y, psi, _ = tr.at(10.0)
    u, v = project([(*tr.at(40.0)[:2], 0.0)], Pose(x, y, psi), P.camera, W, H)[0]
    assert abs(u - W / 2) < 5 and H / 2 < v < H
