"""The experimenter service's API with FastAPI's TestClient: auth, studies, participants, a
simulated session in-process through the service gives masc sim's trials.csv rows, surveys with
idempotency, clear 4xx for bad input."""

from __future__ import annotations

import csv
import io

import pytest
from fastapi.testclient import TestClient

from masc.lab.sim import SimOptions, run_study
from masc.lab.studies import load_study
from services.experimenter_api.main import Runtime, create_app
from services.experimenter_api.settings import Settings

OVER = {"autonomy": "geometric", "workload": "known:50", "max_time_s": 10.0}


@pytest.fixture
def app(tmp_path):
    settings = Settings(data=tmp_path / "lab", profile=None, supervise=False, token="exp-token")
    with TestClient(create_app(settings, Runtime(settings))) as client:
        yield client


def auth(token: str = "exp-token") -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_tokens_401_and_403(app):
    assert app.get("/api/studies").status_code == 401
    assert app.get("/api/studies", headers=auth("nope")).status_code == 403
    assert app.get("/api/studies", headers=auth()).status_code == 200
    app.post("/api/participants", json={}, headers=auth())
    s = app.post(
        "/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=auth()
    ).json()
    ptok = s["participant_token"]
    # a participant token opens its own pages and nothing of the experimenter's
    assert app.get("/api/participant/state", headers=auth(ptok)).status_code == 200
    for path in ("/api/studies", "/api/participants", f"/api/sessions/{s['id']}"):
        assert app.get(path, headers=auth(ptok)).status_code == 403
    assert app.get("/api/participant/state").status_code == 401
    assert app.get("/api/participant/state", headers=auth()).status_code == 403


def test_participants_and_studies(app):
    h = auth()
    assert app.post("/api/participants", json={}, headers=h).json() == {"code": "sub-01"}
    assert app.post("/api/participants", json={"code": "sub-07"}, headers=h).status_code == 201
    assert app.post("/api/participants", json={}, headers=h).json() == {"code": "sub-02"}
    r = app.post("/api/participants", json={"code": "Jane Doe"}, headers=h)
    assert r.status_code == 422 and "sub-" in r.json()["detail"]
    assert app.post("/api/participants", json={"code": "sub-07"}, headers=h).status_code == 409
    names = {s["name"] for s in app.get("/api/studies", headers=h).json()}
    assert {"exp1", "exp5", "pilot2"} <= names
    sched = app.get("/api/studies/exp3/schedule?participants=2", headers=h).json()
    assert sched == load_study("exp3").schedule(2)
    bad = load_study("exp3").model_dump(mode="json")
    bad.update(name="mine", latin_square={"size": 3})
    r = app.post("/api/studies", json=bad, headers=h)
    assert r.status_code == 422 and "latin_square.size" in r.json()["detail"]
    good = {**bad, "latin_square": {"size": 4}}
    assert app.post("/api/studies", json=good, headers=h).status_code == 201
    mine = app.get("/api/studies/mine", headers=h).json()
    assert mine["conditions"] == load_study("exp3").condition_ids
    assert "mine" in {s["name"] for s in app.get("/api/studies", headers=h).json()}
    assert app.get("/api/studies/none", headers=h).status_code == 404


def test_simulated_session_through_the_service_gives_masc_sim_rows(app, tmp_path):
    seed = 5
    opts = SimOptions("exp3", seed, str(tmp_path / "sim"), True, "default", OVER["max_time_s"],
                      OVER["autonomy"], OVER["workload"])  # fmt: skip
    run_study(load_study("exp3"), 1, opts, progress=False)
    with (tmp_path / "sim" / "trials.csv").open() as fh:
        want = list(csv.DictReader(fh))

    h = auth()
    app.post("/api/participants", json={}, headers=h)
    s = app.post(
        "/api/sessions",
        json={"participant": "sub-01", "study": "exp3", "seed": seed, "kind": "simulated",
              "executor": "inprocess", "overrides": OVER},
        headers=h,
    ).json()  # fmt: skip
    sid = s["id"]
    assert app.post(f"/api/sessions/{sid}/simulate", headers=h).status_code == 202
    app.app.state.sessions.wait_idle(sid)
    st = app.get(f"/api/sessions/{sid}", headers=h).json()
    assert st["due"]["kind"] == "done" and st["progress"]["trials_done"] == 4, st
    got = list(csv.DictReader(io.StringIO(app.get("/api/exports/exp3/trials.csv", headers=h).text)))
    assert got == want  # one code path: the same engine, executor and participant
    surveys = app.get("/api/exports/exp3/surveys.csv", headers=h).text
    assert "nasa_tlx" in surveys and "ssq" in surveys
    log = got[0]["log"].split("/")
    r = app.get(f"/api/exports/logs/{log[1]}/{log[2]}/trial.mcap", headers=h)
    assert r.status_code == 200 and r.content[:8] == b"\x89MCAP0\r\n"
    assert app.get("/api/exports/logs/sub-01/..%2Fetc/trial.mcap", headers=h).status_code == 404


def test_participant_answers_consent_and_surveys_once(app):
    h = auth()
    app.post("/api/participants", json={}, headers=h)
    s = app.post("/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=h).json()
    p = auth(s["participant_token"])
    state = app.get("/api/participant/state", headers=p).json()
    assert state["due"]["kind"] == "consent" and "consent" in state["surveys"]
    # a survey before consent: refused with a clear conflict
    r = app.post("/api/participant/surveys/demographics", headers=p, json={
        "key": "k-demo-1", "answers": [{"survey": "demographics",
                                        "answers": {"age": 30, "driving_years": 8}}]})  # fmt: skip
    assert r.status_code == 409 and "not due" in r.json()["detail"]
    assert app.post("/api/participant/consent", json={"agree": True}, headers=p).status_code == 200
    body = {"key": "k-demo-1", "answers": [
        {"survey": "demographics", "answers": {"age": 300, "driving_years": 8}}]}  # fmt: skip
    r = app.post("/api/participant/surveys/demographics", json=body, headers=p)
    assert r.status_code == 422 and "outside" in r.json()["detail"]
    body["answers"][0]["answers"]["age"] = 30
    r1 = app.post("/api/participant/surveys/demographics", json=body, headers=p).json()
    r2 = app.post("/api/participant/surveys/demographics", json=body, headers=p).json()
    assert r1["stored"] is True and r2["stored"] is False
    assert r2["due"]["kind"] == "setup"
    journal = app.app.state.store.journal(s["id"])
    assert [e["e"] for e in journal] == ["consent", "survey"]
    # bad JSON shapes are 422, never 500
    for bad in ({"key": "short", "answers": []}, {"answers": [{"survey": "nope"}]}, [], "x"):
        r = app.post("/api/participant/surveys/ssq-pre", json=bad, headers=p)
        assert r.status_code == 422, (bad, r.text)


def test_trial_controls_need_a_deployment(app):
    h = auth()
    app.post("/api/participants", json={}, headers=h)
    sid = app.post(
        "/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=h
    ).json()["id"]
    r = app.post(f"/api/sessions/{sid}/trial/start", json={}, headers=h)
    assert r.status_code == 409 and "consent" in r.json()["detail"]
    r = app.post(f"/api/sessions/{sid}/trial/restart", json={}, headers=h)
    assert r.status_code == 409
    r = app.post("/api/sessions", json={"participant": "sub-09", "study": "exp3"}, headers=h)
    assert r.status_code == 409 and "no participant" in r.json()["detail"]
    body = {"participant": "sub-01", "study": "exp3", "kind": "human", "executor": "inprocess"}
    r = app.post("/api/sessions", json=body, headers=h)
    assert r.status_code == 409 and "real time" in r.json()["detail"]
    assert app.get("/api/sessions/999", headers=h).status_code == 404
