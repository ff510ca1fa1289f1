"""The experimenter service killed (SIGKILL) right after each commit to its store, and started
again on the same data: the schedule is intact, no trial is duplicated or skipped, and every
submitted answer is there once (a client that lost the answer to its request sends it again with
the same idempotency key)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from masc.lab.studies import load_study
from masc.runtime.bus import free_port
from schemas.survey import SURVEYS
from services.experimenter_api.store import KILL_AFTER_ENV, Store

TOKEN = "crash-test-token"
H = {"Authorization": f"Bearer {TOKEN}"}
OVER = {"autonomy": "geometric", "workload": "known:50", "max_time_s": 8.0}


class Service:
    def __init__(self, data: Path) -> None:
        self.data = data
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        data.mkdir(parents=True, exist_ok=True)
        (data / "experimenter.token").write_text(TOKEN + "\n")

    def start(self, kill_after: int | None = None) -> None:
        env = dict(os.environ)
        env.pop(KILL_AFTER_ENV, None)
        if kill_after is not None:
            env[KILL_AFTER_ENV] = str(kill_after)
        with (self.data / "service.err").open("ab") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "services.experimenter_api.main", "--data", str(self.data),
                 "--port", str(self.port), "--profile", ""],
                stdout=subprocess.DEVNULL, stderr=err, env=env,
            )  # fmt: skip
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                httpx.get(self.url + "/api/health", timeout=1.0)
                return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise AssertionError("service did not come up")

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        if self.alive():
            assert self.proc is not None
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(10)


def call(svc: Service, method: str, path: str, **kw):
    """One request; None when the service died under it (the answer was lost)."""
    try:
        return httpx.request(method, svc.url + path, timeout=30.0, **kw)
    except httpx.HTTPError:
        return None


def answer_page(page: dict) -> dict:
    d = SURVEYS[page["survey"]]
    answers = {}
    for it in d.items:
        answers[it.id] = True if it.kind == "boolean" else (it.min or 0)
    return {"survey": page["survey"], "answers": answers, "half": page["half"]}


def person(svc: Service, sid: int, token: str) -> str:
    """A participant and experimenter as the pages would act, driven by what is due; returns
    what is due when they cannot go on (a trial needs the rig)."""
    p = {"Authorization": f"Bearer {token}"}
    for _ in range(50):
        r = call(svc, "GET", "/api/participant/state", headers=p)
        if r is None:
            return "dead"
        due = r.json()["due"]
        if due["kind"] == "consent":
            r = call(svc, "POST", "/api/participant/consent", json={"agree": True}, headers=p)
        elif due["kind"] == "survey":
            body = {
                "key": f"{due['step']}-once",
                "answers": [answer_page(pg) for pg in due["pages"]],
            }
            r = call(svc, "POST", f"/api/participant/surveys/{due['step']}", json=body, headers=p)
        elif due["kind"] == "setup":
            r = call(svc, "POST", f"/api/sessions/{sid}/setup/{due['step']}", headers=H,
                     json={"result": {"zero_nm": 0.01}})  # fmt: skip
        else:
            return due["kind"]
        if r is None:
            return "dead"
        assert r.status_code < 500, r.text
    raise AssertionError("no progress")


@pytest.mark.slow
def test_killed_after_every_commit_of_the_pre_trial_steps(tmp_path):
    svc = Service(tmp_path / "lab")
    svc.start()
    call(svc, "POST", "/api/participants", json={"code": "sub-03"}, headers=H)
    s = call(svc, "POST", "/api/sessions", json={"participant": "sub-03", "study": "exp3"},
             headers=H).json()  # fmt: skip
    svc.stop()
    kills = 0
    for n in range(1, 12):  # consent, demographics, setup-wheel, ssq-pre: kill after each
        svc.start(kill_after=1)
        what = person(svc, s["id"], s["participant_token"])
        if what != "dead":
            svc.stop()
            break
        kills += 1
        svc.proc.wait(10)  # type: ignore[union-attr]
        assert svc.proc.returncode == -signal.SIGKILL  # type: ignore[union-attr]
        assert n < 11
    assert kills == 4 and what == "trial"
    store = Store(svc.data)
    events = [e["e"] for e in store.journal(s["id"])]
    assert events == ["consent", "survey", "setup", "survey"]
    steps = [r[0] for r in store.con.execute("SELECT step FROM submissions ORDER BY at")]
    assert steps == ["demographics", "ssq-pre"]  # each answer once, none lost


@pytest.mark.slow
def test_killed_mid_simulation_resumes_without_duplicates(tmp_path):
    svc = Service(tmp_path / "lab")
    svc.start()
    call(svc, "POST", "/api/participants", json={"code": "sub-01"}, headers=H)
    s = call(svc, "POST", "/api/sessions", headers=H, json={
        "participant": "sub-01", "study": "exp3", "seed": 2, "kind": "simulated",
        "executor": "inprocess", "training": False, "overrides": OVER}).json()  # fmt: skip
    svc.stop()
    sid = s["id"]
    # commits of the session: consent, demographics, set-up, ssq, then per trial begin, outcome,
    # note and survey: kill inside the first, second and last trials, mid-attempt and mid-survey
    for kill_after in (5, 3, 4, 2):
        svc.start(kill_after=kill_after)
        call(svc, "POST", f"/api/sessions/{sid}/simulate", headers=H)
        svc.proc.wait(120)  # type: ignore[union-attr]
    svc.start()
    r = call(svc, "POST", f"/api/sessions/{sid}/simulate", headers=H)
    assert r is not None and r.status_code == 202
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        st = call(svc, "GET", f"/api/sessions/{sid}", headers=H).json()
        if st["due"]["kind"] == "done" and st["phase"] == "idle":
            break
        time.sleep(0.5)
    assert st["due"]["reason"] == "completed", st
    rows = call(svc, "GET", "/api/exports/exp3/trials.csv", headers=H).text.splitlines()[1:]
    order = load_study("exp3").order(0)
    assert [r.split(",")[1:3] for r in rows] == [[str(i + 1), c] for i, c in enumerate(order)]
    attempts = call(svc, "GET", f"/api/sessions/{sid}/attempts", headers=H).json()
    interrupted = [a for a in attempts if a["state"] == "interrupted"]
    assert interrupted and all(a["flags"] == ["interrupted"] for a in interrupted)
    # every interrupted attempt was run again as the next attempt of the same trial
    for a in interrupted:
        assert any(b["slot"] == a["slot"] and b["attempt"] == a["attempt"] + 1 for b in attempts)
    svc.stop()
    journal = Store(svc.data).journal(sid)
    begun = [e["trial"] for e in journal if e["e"] == "begin"]
    assert len(begun) == len(set(begun)), "no attempt ran twice under the same id"
    assert json.dumps(journal)  # the journal is plain JSON throughout
