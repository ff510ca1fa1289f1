"""The page server over HTTP: public state without truth, stimuli, keyboard answers, sources."""

from __future__ import annotations

import io

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

import schemas
from schemas import unstamped
from schemas.surveillance import SurveillanceResponse, SurveillanceSet
from services.surveillance.page import create_app
from services.surveillance.params import load
from services.surveillance.sources import FeedSource, InProcessSource, planner

P = load()


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def rig():
    clock = Clock()
    cfg = schemas.TrialConfig(urgency="high", max_time_s=60.0, seed=3)
    src = InProcessSource(cfg, schedule_by="time", clock=clock, threaded=False)
    app = create_app(src)
    with TestClient(app) as client:
        yield client, src, clock


def advance(src: InProcessSource, clock: Clock, to_s: float) -> None:
    while src.now() < to_s + 1e-6:
        clock.t += src.core.period_s
        src.step_to(src.now())


def test_page_and_assets_are_served(rig):
    client, _, _ = rig
    html = client.get("/")
    assert html.status_code == 200 and "app.js" in html.text
    for path in ("/static/app.js", "/static/style.css"):
        assert client.get(path).status_code == 200
    cfg = client.get("/config").json()
    assert cfg["danger_keys"] == P.page.danger_keys and cfg["clear_keys"] == P.page.clear_keys


def test_state_never_carries_the_truth(rig):
    client, src, clock = rig
    assert client.get("/state").json()["phase"] == "idle"
    advance(src, clock, P.first_set_delay_s)
    st = client.get("/state").json()
    assert st["phase"] == "set"
    assert "truth" not in st and "difficulty" not in st
    assert not any(v in ("danger", "clear") for v in st.values())
    # The core's own message does carry it (for the log).
    assert src.core._last_set is not None and src.core._last_set.truth in ("danger", "clear")


def test_stimulus_only_for_announced_seeds(rig):
    client, src, clock = rig
    advance(src, clock, P.first_set_delay_s)
    seed = client.get("/state").json()["stimulus_seed"]
    r = client.get(f"/stimulus/{seed}.png")
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    img = np.asarray(Image.open(io.BytesIO(r.content)).convert("RGB"))
    assert img.shape[0] > 300 and img.astype(float).std() > 10.0
    # A seed that was never shown (e.g. the next set's) is not served: nothing to probe ahead.
    next_seed, _, _ = src.core.planned(src.core.task.next_set_id)
    assert client.get(f"/stimulus/{next_seed}.png").status_code == 404
    assert client.get("/stimulus/-1.png").status_code == 422
    assert client.get("/stimulus/abc.png").status_code == 422


def test_keyboard_answer_is_scored_by_the_core(rig):
    client, src, clock = rig
    advance(src, clock, P.first_set_delay_s)
    st = client.get("/state").json()
    clock.t += 0.6
    r = client.post("/response", json={"set_id": st["set_id"], "answer": "danger"})
    assert r.status_code == 202
    clock.t += 0.04
    src.step_to(src.now())
    (out,) = src.outcomes
    assert out.set_id == st["set_id"] and out.answer == "danger" and out.answer_input == "keyboard"
    assert out.response_time_s == pytest.approx(0.6, abs=1e-6)  # press time - onset
    assert client.get("/state").json()["phase"] == "transition"
    # A second key press for the same set is forwarded but does not count.
    client.post("/response", json={"set_id": st["set_id"], "answer": "clear"})
    src.step_to(src.now())
    assert len(src.outcomes) == 1 and src.core.ignored[-1].reason == "repeat"


@pytest.mark.parametrize(
    "body",
    [
        {"set_id": 0, "answer": "maybe"},
        {"set_id": -1, "answer": "danger"},
        {"set_id": "0", "answer": "danger"},
        {"set_id": 0.5, "answer": "danger"},
        {"set_id": 0, "answer": "danger", "truth": "danger"},
        {"answer": "danger"},
    ],
)
def test_bad_answers_are_rejected_with_4xx(rig, body):
    client, src, _ = rig
    r = client.post("/response", json=body)
    assert r.status_code == 422
    src.step_to(src.now())
    assert src.core.ignored == [] and src.outcomes == []


def test_feed_source_tracks_bus_sets_and_publishes_answers():
    sent: list[SurveillanceResponse] = []
    feed = FeedSource(sent.append)
    changes = []
    feed.add_listener(changes.append)

    def msg(set_id, phase, seed=42, truth="danger"):
        return SurveillanceSet(
            header=unstamped(),
            set_id=set_id,
            phase=phase,
            onset_s=1.0,
            deadline_s=2.5,
            pace_s=1.5,
            stimulus_seed=seed,
            difficulty=0.5,
            truth=truth,
            urgency="high",
        )

    feed.on_set(msg(0, "set"))
    feed.on_set(msg(0, "set"))  # a republish is no change
    feed.on_set(msg(0, "transition"))
    assert [c.phase for c in changes] == ["set", "transition"]
    st = feed.state()
    assert st is not None and st.stimulus_seed is None and st.version == 1
    key = feed.stimulus(42)
    assert key is not None and key.danger and key.difficulty == 0.5
    assert feed.stimulus(43) is None
    feed.respond(0, "clear")
    (r,) = sent
    assert r.input == "keyboard" and r.answer == "clear" and r.set_id == 0
    schemas.TOPICS["surveillance/response"].type.model_validate_json(r.model_dump_json())


def test_feed_source_page_serves_what_the_bus_announced():
    sent: list[SurveillanceResponse] = []
    feed = FeedSource(sent.append)
    app = create_app(feed)
    with TestClient(app) as client:
        assert client.get("/state").status_code == 503
        feed.on_set(
            SurveillanceSet(
                header=unstamped(),
                set_id=4,
                phase="set",
                onset_s=1.0,
                deadline_s=7.5,
                pace_s=6.5,
                stimulus_seed=9,
                difficulty=0.2,
                truth="clear",
                urgency="low",
            )
        )
        st = client.get("/state").json()
        assert st["set_id"] == 4 and "truth" not in st
        assert client.get("/stimulus/9.png").status_code == 200
        assert client.post("/response", json={"set_id": 4, "answer": "danger"}).status_code == 202
    assert [(r.set_id, r.answer) for r in sent] == [(4, "danger")]


def test_planner_predicts_what_the_core_will_show():
    cfg = schemas.TrialConfig(urgency="high", max_time_s=30.0, seed=8)
    predict = planner(cfg)
    src = InProcessSource(cfg, schedule_by="time", clock=Clock(), threaded=False)
    for i in range(12):
        seed, truth, difficulty = src.core.planned(i)
        key = predict(i)
        assert (key.seed, key.danger, key.difficulty) == (seed, truth == "danger", difficulty)
    feed = FeedSource(lambda r: None, predict=predict)
    assert feed.upcoming() == []
    feed.on_set(
        SurveillanceSet(
            header=unstamped(),
            set_id=3,
            phase="transition",
            onset_s=1.0,
            deadline_s=2.5,
            pace_s=1.5,
            stimulus_seed=predict(3).seed,
            difficulty=0.5,
            truth="clear",
        )
    )
    assert feed.upcoming() == [predict(4)]
