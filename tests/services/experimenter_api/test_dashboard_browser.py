"""The experimenter's dashboard and the participant's survey page in headless Chromium, against
the experimenter service as a process of its own (no deployment: in-silico sessions, set-up
steps marked by hand):

- the experimenter signs in (a wrong token is refused), sees a custom study refused with the
  study rules' message and then created, adds a participant, creates an in-silico session,
  simulates it, sees its attempts and the last attempt's figure, downloads trials.csv (the same
  as the API's);
- a participant opens the survey page with the one-time code, gives consent, answers the
  demographics with the keyboard and the sickness questionnaire with clicks; what is stored is
  what was entered; a second submission is refused by the page itself;
- the service stopped: both pages say it cannot be reached; started again on the same data, both
  recover by themselves; the bus's router stopped: the dashboard says the bus cannot be reached,
  and recovers when it is back;
- axe-core finds no serious or critical accessibility violation on either page."""

from __future__ import annotations

import csv
import io
import json
import shutil
import signal
import subprocess
import sys

import httpx
import pytest
from masc_live_samples import AXE, CHROMIUM, CHROMIUM_ARGS, service

from masc.runtime.bus import free_port
from schemas.survey import SURVEYS

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(shutil.which(CHROMIUM) is None, reason="needs Debian's chromium"),
    pytest.mark.skipif(not AXE.exists(), reason="needs the pages' npm modules (make setup)"),
]

STUDY = {
    "name": "tiny",
    "participants": 2,
    "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 8.0},
    "factors": [{"name": "consolidation", "levels": [
        {"id": "none", "set": {"consolidation": "none"}},
        {"id": "adaptive", "set": {"consolidation": "adaptive"}}]}],
    "latin_square": {"size": 2},
    "tracks": ["gen:1:300", "gen:2:300"],
    "surveys": ["trust_scale"],
    "training": [],
    "session": {"ssq": {"before": True, "after": False}},
}  # fmt: skip


def axe_check(page) -> list[dict]:
    """axe-core's serious and critical violations on the page as it is."""
    page.add_script_tag(path=str(AXE))
    res = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
    return [
        {"id": v["id"], "impact": v["impact"], "nodes": [n["target"] for n in v["nodes"]][:5]}
        for v in res["violations"]
        if v["impact"] in ("serious", "critical")
    ]


def sign_in(page, url: str, token: str) -> None:
    page.goto(url + "/dashboard")
    page.fill("#token", "not-the-token")
    page.click("#login")
    page.wait_for_function("document.getElementById('login-error').textContent.length > 0")
    assert "not the experimenter" in page.text_content("#login-error")
    page.fill("#token", token)
    page.keyboard.press("Enter")
    page.wait_for_selector("#app:not([hidden])")
    page.wait_for_function("document.body.dataset.stream === 'open'")


def test_dashboard_and_survey_page(tmp_path):
    from playwright.sync_api import sync_playwright

    port = free_port()
    errors: list[str] = []
    with (
        service(tmp_path / "lab", port, "--profile", "") as svc,
        sync_playwright() as pw,
    ):
        url, token = svc.url, svc.token
        api = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=60)
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            ctx = browser.new_context(viewport={"width": 1600, "height": 1000},
                                      accept_downloads=True)  # fmt: skip
            dash = ctx.new_page()
            dash.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            dash.on("pageerror", lambda e: errors.append(str(e)))
            sign_in(dash, url, token)
            # the token stays in this tab's sessionStorage, never in the address
            assert token not in dash.url
            assert dash.evaluate("sessionStorage.getItem('masc-experimenter-token')") == token

            # -- a custom study: refused with the rules' message, then created
            dash.click("#custom-box summary")
            bad = {**STUDY, "latin_square": {"size": 3}}
            dash.fill("#study-json", json.dumps(bad))
            dash.click("#study-create")
            dash.wait_for_selector("#study-msg.error")
            assert "latin_square.size" in dash.text_content("#study-msg")
            dash.fill("#study-json", json.dumps(STUDY))
            dash.click("#study-create")
            dash.wait_for_selector("#study-msg.okmsg")
            dash.wait_for_function("document.getElementById('study-select').value === 'tiny'")
            dash.click("#schedule-box summary")
            dash.wait_for_selector("#schedule tr >> text=sub-02")
            sched = api.get("/api/studies/tiny/schedule").json()
            assert dash.text_content("#schedule").count("adaptive") == sum(
                o.count("adaptive") for o in sched.values())  # fmt: skip

            # -- a participant and an in-silico session, simulated to its end
            dash.click("#participant-add")
            dash.wait_for_selector("#participants >> text=sub-01")
            dash.select_option("#ns-kind", "simulated")
            dash.select_option("#ns-executor", "inprocess")
            dash.click("#session-create")
            dash.wait_for_selector("#session-msg.okmsg")
            dash.wait_for_selector("#btn-simulate:not([hidden])")
            dash.click("#btn-simulate")
            dash.wait_for_function("document.body.dataset.due === 'done'", timeout=240_000)
            assert "completed" in dash.text_content("#due")
            dash.wait_for_selector("#attempts tbody tr:nth-child(2)")
            rows = dash.locator("#attempts tbody tr")
            assert rows.count() == 2 and "kept" in rows.nth(0).text_content()
            # the last attempt's figure (the first one's may be drawn while the second runs)
            dash.wait_for_function("(() => { const p = document.getElementById('plot');"
                                   " return p.dataset.trial === 'sub-01-t02-a0'"
                                   " && p.naturalWidth > 300; })()", timeout=60_000)  # fmt: skip
            assert dash.evaluate("document.getElementById('p-trials').value") == 2
            with dash.expect_download() as dl:
                dash.click("#dl-trials")
            raw = dl.value.path().read_bytes()
            assert raw == api.get("/api/exports/tiny/trials.csv").content
            got = raw.decode()
            rows_csv = list(csv.DictReader(io.StringIO(got)))
            assert [r["participant"] for r in rows_csv] == ["sub-01", "sub-01"]

            # -- a person's session: the participant's page from the one-time code
            dash.click("#participant-add")
            dash.wait_for_selector("#participants >> text=sub-02")
            dash.select_option("#ns-participant", "sub-02")
            dash.select_option("#ns-kind", "human")
            dash.select_option("#ns-executor", "realtime")
            dash.click("#session-create")
            dash.wait_for_function(
                "document.getElementById('s-participant').textContent === 'sub-02'"
            )
            dash.click("#btn-pair")
            dash.wait_for_selector("#pair:not([hidden]) svg")
            link = dash.get_attribute("#pair-link", "href")
            sid = int(dash.input_value("#session-select"))
            surv = ctx.new_page()
            surv.set_viewport_size({"width": 1024, "height": 768})
            surv.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            surv.on("pageerror", lambda e: errors.append(str(e)))
            surv.goto(link)
            surv.wait_for_selector("#agree")
            assert "#" not in surv.url  # the code is dropped from the address once used
            assert axe_check(surv) == []
            surv.click("label[for=agree]")
            surv.click("button[type=submit]")
            surv.wait_for_selector("#i-age")
            assert dash.wait_for_function("document.getElementById('s-consent').textContent"
                                          " === 'given'")  # fmt: skip
            surv.click("#i-age")
            surv.keyboard.type("34")
            surv.keyboard.press("Tab")
            surv.keyboard.type("12.5")
            assert axe_check(surv) == []
            surv.keyboard.press("Enter")  # submits the page
            surv.wait_for_function("window.mascSurvey.view === 'wait'")
            assert "wait for the experimenter" in surv.text_content("main")

            # -- the wheel's set-up marked by hand (no deployment here), then the SSQ
            dash.wait_for_selector("#setup-due:not([hidden])")
            dash.click("#btn-setup-done")
            surv.wait_for_selector(
                "fieldset.item legend >> text=General discomfort", timeout=10_000
            )
            labels = ["None", "Slight", "Moderate", "Severe"]
            want = {}
            items = surv.locator("fieldset.item")
            for i in range(items.count()):
                v = (i * 7) % 3  # never "severe": the session would stop
                items.nth(i).locator("label", has_text=labels[v]).click()
                want[i] = v
            surv.click("#submit")
            surv.wait_for_function("window.mascSurvey.submitted.includes('ssq-pre')")
            # the page turned itself off: nothing to send twice
            assert surv.locator("#submit").count() == 0
            # the same submission again (its idempotency key) is stored once
            body = surv.evaluate("window.mascSurvey.lastBody")
            ptok = api.get(f"/api/sessions/{sid}/token").json()["participant_token"]
            r = httpx.post(url + "/api/participant/surveys/ssq-pre", json=body,
                           headers={"Authorization": f"Bearer {ptok}"})  # fmt: skip
            assert r.status_code == 200 and r.json()["stored"] is False, r.text
            rows = list(csv.DictReader(io.StringIO(api.get("/api/exports/tiny/surveys.csv").text)))
            mine = {r["survey"]: r for r in rows if r["participant"] == "sub-02"}
            assert mine["demographics"]["item_age"] == "34"
            assert float(mine["demographics"]["item_driving_years"]) == 12.5
            ssq = [int(mine["ssq"][f"item_{it.id}"]) for it in SURVEYS["ssq"].items]
            assert ssq == [want[i] for i in range(16)]
            assert [r["step"] for r in rows if r["participant"] == "sub-02"].count("ssq-pre") == 1
            dash.wait_for_function("document.body.dataset.due === 'trial'")
            dash.wait_for_function("document.querySelectorAll('#setup-results tr').length === 1")
            assert dash.evaluate("document.getElementById('btn-start').disabled") is False
            violations = axe_check(dash)
            assert violations == [], violations

            # -- the service stops: both pages say so; it comes back: both recover
            svc.stop()
            dash.wait_for_function("document.getElementById('offline').dataset.what === 'service'",
                                   timeout=20_000)  # fmt: skip
            assert "cannot be reached" in dash.text_content("#offline")
            surv.wait_for_selector("#offline:not([hidden])", timeout=20_000)
            assert "Cannot reach" in surv.text_content("#offline")
            svc.start()
            dash.wait_for_function("document.getElementById('offline').hidden", timeout=30_000)
            dash.wait_for_function("document.body.dataset.stream === 'open'")
            surv.wait_for_selector("#offline", state="hidden", timeout=30_000)
            assert surv.evaluate("window.mascSurvey.view") == "wait"
            dash.wait_for_function("document.getElementById('conn-service').textContent"
                                   " === 'service: ok'")  # fmt: skip
        finally:
            browser.close()
    # the one console error allowed: the requests that failed while the service was down
    real = [e for e in errors if "Failed to load resource" not in e and "ERR_" not in e]
    assert real == [], real


def test_dashboard_says_when_the_bus_is_unreachable_and_recovers(tmp_path):
    """The service up, its router gone: the dashboard says the bus cannot be reached (a bar and
    a critical alert); the router back on the same port: both go by themselves."""
    from playwright.sync_api import sync_playwright

    rport = free_port()
    endpoint = f"tcp/127.0.0.1:{rport}"
    router = Router(endpoint)
    args = ("--profile", "", "--connect", endpoint, "--no-supervise")
    try:
        with (
            service(tmp_path / "lab", free_port(), *args) as svc,
            sync_playwright() as pw,
        ):
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                dash = browser.new_page(viewport={"width": 1400, "height": 900})
                sign_in(dash, svc.url, svc.token)
                dash.wait_for_function("document.getElementById('conn-bus').textContent"
                                       " === 'bus: ok'")  # fmt: skip
                assert dash.evaluate("document.getElementById('offline').hidden") is True
                router.stop()
                dash.wait_for_function("document.getElementById('offline').dataset.what"
                                       " === 'bus'", timeout=20_000)  # fmt: skip
                assert "bus (Zenoh router) cannot be reached" in dash.text_content("#offline")
                dash.wait_for_selector("#alerts [data-alert=bus]", timeout=5_000)
                assert dash.text_content("#conn-bus") == "bus: unreachable"
                router.start()
                dash.wait_for_function("document.getElementById('offline').hidden",
                                       timeout=60_000)  # fmt: skip
                dash.wait_for_selector("#alerts [data-alert=bus]", state="detached",
                                       timeout=5_000)  # fmt: skip
                assert dash.text_content("#conn-bus") == "bus: ok"
            finally:
                browser.close()
    finally:
        router.stop()


class Router:
    """`python -m masc.runtime.router` on an endpoint, stoppable and startable again."""

    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self.proc: subprocess.Popen[bytes] | None = None
        self.start()

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "masc.runtime.router", "--listen", self.endpoint],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
        assert self.proc.stdout is not None
        self.proc.stdout.readline()  # "router listening on ..."

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.proc = None
