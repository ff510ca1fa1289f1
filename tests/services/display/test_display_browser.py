"""The driver view in headless Chromium (WebGL on SwiftShader): it loads without console errors,
and its pixels show the road, the centre line, the obstacle and the hook where the camera model
puts them for a logged pose; a pose 1 m to the left moves them to the right. Both themes."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from masc_display_samples import (
    CHROMIUM,
    CHROMIUM_ARGS,
    blobs,
    nearest,
    pixels,
    pose_on_track,
    post,
    replay_server,
    write_pose_log,
)

from schemas import TrialConfig
from services.display.camera import Pose, project, vehicle_point
from services.display.params import load
from services.display.scene import dash_stations
from world.track import load_track

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
]

W, H = 1280, 720
P = load()
CFG = TrialConfig(trial_id="pose", track="gen:3:450", obstacles=True, obstacle_count=1)
TRACK = load_track(CFG.track, True, 1)
S0 = TRACK.obstacles_s[0] - 35.0  # 35 m before the obstacle
#: MASC_DOC_SCREENSHOTS=1 refreshes the screenshots in the docs; otherwise they go to tmp_path.
DOC_IMG = Path(__file__).resolve().parents[3] / "docs" / "img"


def classify(img, theme: str) -> dict:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    if theme == "road":
        obstacle = (g > 120) & (g > 2 * r) & (g > 2 * b)
        line = (r > 225) & (g > 225) & (b > 225)
    else:
        obstacle = (r > 110) & (r > 2.2 * g) & (r > 2.2 * b)
        line = (g > 120) & (g > 2 * r) & (g > 2 * b)
    hook = (r > 200) & (g > 160) & (g < 235) & (b < 60)
    return {"obstacle": obstacle, "line": line, "hook": hook}


def expected(pose: Pose, theme: str) -> dict:
    cam, bp = P.camera, P.bonnet
    ox, oy = TRACK.obstacle_xy()[0]
    obstacle = project([(ox, oy, P.scene.obstacle_height_m / 2)], pose, cam, W, H)[0]
    if theme == "road":
        marks = [s for s in dash_stations(TRACK, P.scene) if 13.0 < s - S0 < 50.0]
    else:
        # far dots run together into a line: the nearer ones are told apart
        marks = [k * P.scene.dot_spacing_m for k in range(200)]
        marks = [s for s in marks if 13.0 < s - S0 < 30.0]
    line = project([(*TRACK.at(s)[:2], 0.0) for s in marks], pose, cam, W, H)
    h = bp.hook_height_m
    hook = project([vehicle_point(pose, cam, bp.front_m - 0.02, 0.0, -bp.drop_m + h / 3)],
                   pose, cam, W, H)[0]  # fmt: skip
    return {"obstacle": obstacle, "line": line, "hook": hook}


@pytest.fixture(scope="module")
def pose_log(tmp_path_factory):
    x0, y0, yaw = pose_on_track(TRACK, S0)
    x1, y1, _ = pose_on_track(TRACK, S0, left_m=1.0)
    path = tmp_path_factory.mktemp("pose") / "trial.mcap"
    return write_pose_log(path, CFG, [(0.0, x0, y0, yaw), (2.0, x1, y1, yaw)]), [
        Pose(x0, y0, yaw),
        Pose(x1, y1, yaw),
    ]


@pytest.mark.parametrize("theme", ["road", "offroad"])
def test_pixels_match_the_camera_model(pose_log, theme, tmp_path):
    from playwright.sync_api import sync_playwright

    log, poses = pose_log
    errors: list[str] = []
    found_u: dict[str, list[float]] = {"obstacle": [], "line": [], "hook": []}
    with replay_server(log, "--paused", "--theme", theme) as (url, _), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": W, "height": H})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_selector('body[data-ready="1"]', timeout=30_000)
            renderer = page.evaluate("window.mascDisplay.renderer")
            assert "SwiftShader" in renderer, renderer
            for i, (t, pose) in enumerate(zip((1.0, 3.0), poses, strict=True)):
                n = page.evaluate("window.mascDisplay.drawn")
                post(url + "replay/seek", f"t_s={t}")
                page.wait_for_function(f"window.mascDisplay.drawn > {n}", timeout=10_000)
                page.wait_for_function("window.mascDisplay.presented >= window.mascDisplay.drawn")
                shot = page.screenshot()
                (tmp_path / f"{theme}-{i}.png").write_bytes(shot)
                img = pixels(shot)
                masks = classify(img, theme)
                want = expected(pose, theme)
                # the road around the centre line, the ground beyond its edge
                road_pt, grass_pt = project([(*pose_on_track(TRACK, S0 + 40, 5.0)[:2], 0.0),
                                             (*pose_on_track(TRACK, S0 + 40, 15.0)[:2], 0.0)],
                                            pose, P.camera, W, H)  # fmt: skip
                road_rgb = img[round(road_pt[1]), round(road_pt[0])]
                grass_rgb = img[round(grass_pt[1]), round(grass_pt[0])]
                if theme == "road":
                    assert abs(road_rgb[0] - road_rgb[1]) < 12 and 80 < road_rgb[0] < 170, road_rgb
                    assert grass_rgb[1] > grass_rgb[0] + 20, grass_rgb
                else:
                    assert road_rgb[0] > 180 and road_rgb[0] > road_rgb[2] + 40, road_rgb
                    assert road_rgb.sum() > grass_rgb.sum() + 60, (road_rgb, grass_rgb)
                for what in ("obstacle", "hook"):
                    u, v = want[what]
                    d, fu = nearest(blobs(masks[what]), u, v)
                    assert d <= 10.0, (theme, i, what, d, (u, v))
                    found_u[what].append(fu)
                line_blobs = blobs(masks["line"], min_px=3)
                # marks the obstacle hides are not looked for
                ob = masks["obstacle"]
                marks = [(u, v) for u, v in want["line"]
                         if not ob[max(0, round(v) - 8) : round(v) + 9,
                                   max(0, round(u) - 8) : round(u) + 9].any()]  # fmt: skip
                assert len(marks) >= 2, want["line"]
                ds = [nearest(line_blobs, u, v) for u, v in marks]
                assert max(d for d, _ in ds) <= 10.0, (theme, i, ds, want["line"])
                found_u["line"].append(ds[0][1])
        finally:
            browser.close()
    # 1 m to the left: the world moves to the right on screen; the hook stays with the car
    assert found_u["obstacle"][1] > found_u["obstacle"][0] + 5
    assert found_u["line"][1] > found_u["line"][0] + 5
    assert abs(found_u["hook"][1] - found_u["hook"][0]) < 2
    assert errors == [], errors


@pytest.mark.parametrize("theme", ["road", "offroad"])
def test_theme_screenshots(theme, tmp_path):
    """The README's screenshot of each theme (MASC_DOC_SCREENSHOTS=1 writes docs/img/): track 1,
    45 m before its first obstacle, 0.8 m left of the centre line; the obstacle, the centre line
    and the hook are in the picture."""
    from playwright.sync_api import sync_playwright

    cfg = TrialConfig(trial_id="shot", track="1", obstacles=True, obstacle_count=4)
    track = load_track("1", True, 4)
    s0 = track.obstacles_s[0] - 45.0
    x, y, yaw = pose_on_track(track, s0, left_m=0.8)
    log = write_pose_log(tmp_path / "trial.mcap", cfg, [(0.0, x, y, yaw)])
    out = (DOC_IMG if os.environ.get("MASC_DOC_SCREENSHOTS") == "1" else tmp_path) / (
        f"display-{theme}.png"
    )
    errors: list[str] = []
    with replay_server(log, "--paused", "--theme", theme) as (url, _), sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": W, "height": H})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url + "?hud=0")
            page.wait_for_selector('body[data-ready="1"]', timeout=30_000)
            page.add_style_tag(content="#replay { display: none !important; }")
            page.wait_for_function("window.mascDisplay.presented >= 1")
            shot = page.screenshot()
        finally:
            browser.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(shot)
    img = pixels(shot)
    masks = classify(img, theme)
    pose = Pose(x, y, yaw)
    ox, oy = track.obstacle_xy()[0]
    u, v = project([(ox, oy, P.scene.obstacle_height_m / 2)], pose, P.camera, W, H)[0]
    assert nearest(blobs(masks["obstacle"]), u, v)[0] <= 10.0
    assert masks["hook"].sum() > 100 and masks["line"].sum() > 100
    assert errors == [], errors
