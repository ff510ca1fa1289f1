"""What the experimenter service adds for its two web pages, through FastAPI's TestClient: the
pages and their modules are served, a one-time pairing code opens a participant's page (once,
for a while), the live stream and the latency reports need the experimenter's token and refuse
bad input with a 4xx, the session's state says the consent and the set-up results, and an
attempt's figure is made from its log."""

from __future__ import annotations

import os

import pytest
from fastapi.testclient import TestClient

from services.experimenter_api.bench import cpu_s
from services.experimenter_api.hub import Latency
from services.experimenter_api.main import Runtime, create_app
from services.experimenter_api.pairing import TTL_S, Pairing
from services.experimenter_api.routers.pages import VENDOR
from services.experimenter_api.settings import Settings

H = {"Authorization": "Bearer exp-token"}


@pytest.fixture
def app(tmp_path):
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token")
    with TestClient(create_app(settings, Runtime(settings))) as client:
        yield client


def test_pages_and_their_modules_are_served(app):
    r = app.get("/", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/dashboard"
    for path, marker in (("/dashboard", "EMERGENCY STOP"), ("/survey", "survey.js")):
        r = app.get(path)
        assert r.status_code == 200 and marker in r.text
        assert r.headers["cache-control"] == "no-store"
    for name in ("dashboard.js", "survey.js", "live.js", "common.js", "style.css"):
        assert app.get(f"/ui/static/{name}").status_code == 200
    assert app.get("/ui/static/../main.py").status_code == 404
    if VENDOR["qrcode"].is_dir():  # installed by make setup (npm ci)
        assert "qrcode" in app.get("/ui/vendor/qrcode/qrcode.js").text
    # the pages are not API: not in the OpenAPI document
    paths = app.get("/openapi.json").json()["paths"]
    assert "/dashboard" not in paths and "/api/live/stream" in paths


def test_a_pairing_code_opens_the_participant_page_once(app):
    app.post("/api/participants", json={}, headers=H)
    s = app.post("/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=H).json()
    sid = s["id"]
    assert app.post(f"/api/sessions/{sid}/pairing").status_code == 401
    assert app.post("/api/sessions/999/pairing", headers=H).status_code == 404
    p = app.post(f"/api/sessions/{sid}/pairing", headers=H).json()
    code = p["code"]
    assert len(code) == 9 and code[4] == "-"
    assert p["path"] == f"/survey#pair={code.replace('-', '')}"
    assert p["expires_in_s"] == TTL_S
    # typed on a tablet: lower case, no dash
    r = app.post("/api/participant/pair", json={"code": code.lower().replace("-", " ")})
    assert r.status_code == 200 and r.json()["participant_token"] == s["participant_token"]
    tok = {"Authorization": f"Bearer {r.json()['participant_token']}"}
    assert app.get("/api/participant/state", headers=tok).json()["due"]["kind"] == "consent"
    # once only; a made-up code; bad input
    assert app.post("/api/participant/pair", json={"code": code}).status_code == 403
    assert app.post("/api/participant/pair", json={"code": "AAAA-BBBB"}).status_code == 403
    assert app.post("/api/participant/pair", json={"code": "x"}).status_code == 422
    assert app.post("/api/participant/pair", json={"code": 5}).status_code == 422
    # a new code replaces the session's earlier one
    first = app.post(f"/api/sessions/{sid}/pairing", headers=H).json()["code"]
    second = app.post(f"/api/sessions/{sid}/pairing", headers=H).json()["code"]
    assert app.post("/api/participant/pair", json={"code": first}).status_code == 403
    assert app.post("/api/participant/pair", json={"code": second}).status_code == 200
    events = app.get(f"/api/sessions/{sid}/events", headers=H).json()
    assert "paired" in [e["action"] for e in events]


def test_pairing_codes_expire():
    pair = Pairing()
    code, ttl = pair.issue(3, now=100.0)
    assert pair.redeem(code, now=100.0 + ttl + 1) is None
    code, _ = pair.issue(3, now=200.0)
    assert pair.redeem(Pairing.pretty(code), now=201.0) == 3


def test_live_endpoints_need_the_token_and_refuse_bad_input(app):
    assert app.get("/api/live/stream").status_code == 401
    assert app.get("/api/live/stream", headers={"Authorization": "Bearer nope"}).status_code == 403
    assert app.post("/api/live/drawn", json={"frames": []}).status_code == 401
    assert app.post("/api/live/drawn", json={"frames": [[1, 2.0]]}, headers=H).json() == {
        "known": 0}  # fmt: skip
    for bad in ({"frames": [[0, 1.0]]}, {"frames": [[1, -1.0]]}, {"frames": [[1, 1e9]]},
                {"frames": [[1]]}, {"frames": [[1, 1.0]] * 600}, {"frames": "x"}, {},
                {"frames": [[1, 1.0]], "more": 1}):  # fmt: skip
        assert app.post("/api/live/drawn", json=bad, headers=H).status_code == 422, bad
    st = app.get("/api/live/stats", headers=H).json()
    assert st["latency"]["samples"] == 0 and st["pages"] == 0 and st["drawn"] == 0
    assert app.get("/api/live/stats?last=10", headers=H).status_code == 200
    for bad in ("0", "-1", "20001", "x"):
        assert app.get(f"/api/live/stats?last={bad}", headers=H).status_code == 422, bad


def test_latency_over_every_sample_or_the_last_ones():
    lat = Latency()
    lat.from_publish_ms.extend([100.0] * 50 + [10.0] * 50)
    lat.from_receive_ms.extend([90.0] * 50 + [5.0] * 50)
    every, last = lat.summary(), lat.summary(50)
    assert every["samples"] == 100 and every["publish_to_drawn_max_ms"] == 100.0
    assert last["samples"] == 50 and last["publish_to_drawn_max_ms"] == 10.0
    assert last["receive_to_drawn_p95_ms"] == 5.0


def test_the_benchmark_reads_a_process_cpu_time():
    spent = cpu_s(os.getpid())
    assert spent is None or spent > 0.0  # None off Linux
    assert cpu_s(2**22 + 7) is None  # no such process


def test_session_state_says_consent_and_setup_results(app):
    app.post("/api/participants", json={}, headers=H)
    s = app.post("/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=H).json()
    assert s["state"]["consent"] == "pending" and s["state"]["setup"] == {}
    tok = {"Authorization": f"Bearer {s['participant_token']}"}
    app.post("/api/participant/consent", json={"agree": True}, headers=tok)
    st = app.get(f"/api/sessions/{s['id']}", headers=H).json()
    assert st["consent"] == "given"
    while st["due"]["kind"] == "survey":  # demographics
        due = st["due"]
        answers = [{"survey": "demographics", "answers": {"age": 30, "driving_years": 10}}]
        app.post(f"/api/participant/surveys/{due['step']}", headers=tok,
                 json={"answers": answers, "key": f"k-{due['step']}"})  # fmt: skip
        st = app.get(f"/api/sessions/{s['id']}", headers=H).json()
    assert st["due"] == {"kind": "setup", "step": "wheel", "detail": {}}
    app.post(f"/api/sessions/{s['id']}/setup/wheel", headers=H,
             json={"ok": False, "result": {"zero_offset_nm": 0.2}})  # fmt: skip
    st = app.get(f"/api/sessions/{s['id']}", headers=H).json()
    assert st["setup"] == {"wheel": {"ok": False, "zero_offset_nm": 0.2}}
    assert st["due"]["kind"] == "setup"  # a failed check is repeated
    # a refused consent
    app.post("/api/participants", json={}, headers=H)
    s2 = app.post(
        "/api/sessions", json={"participant": "sub-02", "study": "exp3"}, headers=H
    ).json()
    app.post("/api/participant/consent", json={"agree": False},
             headers={"Authorization": f"Bearer {s2['participant_token']}"})  # fmt: skip
    assert app.get(f"/api/sessions/{s2['id']}", headers=H).json()["consent"] == "refused"


SHORT = {
    "name": "short",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 8.0},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "adaptive", "set": {"consolidation": "adaptive"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["gen:1:300", "gen:2:300"],
    "surveys": ["nasa_tlx"],
    "tlx_pairwise": True,
    "training": [],
    "session": {"ssq": {"before": False, "after": False}},
}  # fmt: skip


@pytest.mark.slow
def test_an_attempts_figure_from_its_log(app):
    assert app.post("/api/studies", json=SHORT, headers=H).status_code == 201
    app.post("/api/participants", json={}, headers=H)
    s = app.post(
        "/api/sessions",
        headers=H,
        json={
            "participant": "sub-01",
            "study": "short",
            "kind": "simulated",
            "executor": "inprocess",
        },
    )
    sid = s.json()["id"]
    app.post(f"/api/sessions/{sid}/simulate", headers=H)
    app.app.state.sessions.wait_idle(sid, 300)
    attempts = app.get(f"/api/sessions/{sid}/attempts", headers=H).json()
    assert attempts and all(a["state"] == "kept" for a in attempts)
    _, part, trial = attempts[0]["log"].split("/")
    url = f"/api/exports/logs/{part}/{trial}/plot.png"
    assert app.get(url).status_code == 401
    r = app.get(url, headers=H)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n" and len(r.content) > 20_000
    again = app.get(url, headers=H)
    assert again.content == r.content  # made once, kept
    base = "/api/exports/logs"
    for bad in (f"{base}/{part}/nope/plot.png", f"{base}/bob/{trial}/plot.png",
                f"{base}/{part}/..%2F..%2Fetc/plot.png"):  # fmt: skip
        assert app.get(bad, headers=H).status_code == 404, bad
    # the logs themselves are still there under their old names
    assert app.get(f"/api/exports/logs/{part}/{trial}/metrics.json", headers=H).status_code == 200
