"""`masc demo` (`make demo`): a short preset session end to end, the way a lab runs one with a
person, with the simulated participant in the person's place.

It starts the experimenter service (`masc serve`) on the all-in-one deployment (router, every
module its own long-lived process, the recorder), then acts through the service's HTTP API as
the experimenter (participant, session, the wheel set-up measured from the wheel, trial starts)
and as the participant at the survey page (consent, demographics, the sickness questionnaire,
the surveys after each trial). The simulated participant itself, a process of the deployment,
drives and presses the pedal that starts each trial; its answers reach the survey page the way a
person's would: from what it experienced (`participant/report`), through the same answering code
as in silico. When the session is done it leaves, under --out: trials.csv, surveys.csv, the
service's store and every attempt's log (logs/<participant>/<trial>/trial.mcap, metrics.json).

    masc demo [--out DIR] [--study demo] [--port N] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from masc.runtime.bus import Bus, BusArgs, free_port, open_session


def _http() -> Any:
    import httpx

    return httpx


class Api:
    def __init__(self, url: str, token: str) -> None:
        self.url = url
        self.h = {"Authorization": f"Bearer {token}"}

    def __call__(self, method: str, path: str, token: str | None = None, **kw: Any) -> Any:
        h = {"Authorization": f"Bearer {token}"} if token else self.h
        r = _http().request(method, self.url + path, headers=h, timeout=60.0, **kw)
        if r.status_code >= 400:
            raise RuntimeError(f"{method} {path}: {r.status_code} {r.text}")
        return r.json() if r.headers.get("content-type", "").startswith("application/json") else r


def _wait_up(url: str, proc: subprocess.Popen[bytes], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the experimenter service exited ({proc.returncode})")
        try:
            _http().get(url + "/api/health", timeout=1.0)
            return
        except Exception:
            time.sleep(0.2)
    raise RuntimeError("the experimenter service did not come up")


class Reports:
    """The simulated participant's reports after each attempt, by trial id."""

    def __init__(self, bus: Bus) -> None:
        self.inbox = bus.inbox(("participant/report",), any_trial=True)
        self.by_trial: dict[str, dict[str, float]] = {}

    def get(self, trial: str, timeout_s: float = 10.0) -> dict[str, float]:
        deadline = time.monotonic() + timeout_s
        while trial not in self.by_trial and time.monotonic() < deadline:
            for r in self.inbox.poll():
                self.by_trial[r.msg.header.trial_id] = dict(r.msg.values)  # type: ignore[attr-defined]
            time.sleep(0.05)
        if trial not in self.by_trial:
            raise RuntimeError(f"no report of the participant about {trial}")
        return self.by_trial[trial]


def run(a: argparse.Namespace) -> int:
    from services.participant.experience import answer_pages, page_stream
    from services.participant.params import Individual, load_participant_params

    out = Path(a.out)
    if (out / "masc.sqlite").exists():
        print(f"masc demo: {out} holds a demo already; give another --out", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    port = a.port or free_port()
    router = free_port()
    url = f"http://127.0.0.1:{port}"
    argv = [sys.executable, "-m", "services.experimenter_api.main", "--data", str(out),
            "--port", str(port), "--router-port", str(router)]  # fmt: skip
    with (out / "service.log").open("ab") as log:
        svc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)
    try:
        _wait_up(url, svc)
        api = Api(url, (out / "experimenter.token").read_text().strip())
        print(f"experimenter service: {url}/docs  (token in {out / 'experimenter.token'})")
        try:
            from services.display import url as display_url  # the driver view, if installed

            print(f"driver view:          {display_url()}")
        except ImportError:
            pass
        print(f"output folder:        {out}", flush=True)
        code = api("POST", "/api/participants", json={})["code"]
        s = api("POST", "/api/sessions", json={"participant": code, "study": a.study,
                                               "seed": a.seed, "kind": "simulated",
                                               "executor": "realtime"})  # fmt: skip
        sid, ptok = s["id"], s["participant_token"]
        print(f"session {sid}: {code} in study {a.study}, order {s['state']['order']}", flush=True)
        ind = Individual.draw(
            load_participant_params(), "default", int(s["state"]["participant_seed"])
        )
        with open_session(BusArgs(connect=[f"tcp/127.0.0.1:{router}"])) as zs:
            reports = Reports(Bus(zs, "demo", ""))
            last_trial: str | None = None
            while True:
                st = api("GET", f"/api/sessions/{sid}")
                due = st["due"]
                kind = due["kind"]
                if kind == "done":
                    print(f"session done: {due['reason']} {due.get('detail', '')}".rstrip())
                    break
                if kind == "consent":
                    api("POST", "/api/participant/consent", token=ptok, json={"agree": True})
                elif kind == "setup":
                    step = due["step"]
                    if step == "wheel":  # measured in the session's worker: wait for its end
                        api("POST", f"/api/sessions/{sid}/setup/wheel", json={"measure": True})
                        while (st := api("GET", f"/api/sessions/{sid}"))["phase"] == "measuring":
                            time.sleep(0.2)
                        res = st["setup"].get("wheel", {})
                    else:
                        body = {"result": {"simulated": True}}
                        r = api("POST", f"/api/sessions/{sid}/setup/{step}", json=body)
                        res = {"ok": r["setup"]["ok"], **r["setup"]["result"]}
                    print(f"set-up {step}: {res}")
                    if not res.get("ok", False):
                        raise RuntimeError(f"the {step} set-up failed: {res}")
                elif kind == "survey":
                    pages = [(p["survey"], p["half"], p["pairwise"]) for p in due["pages"]]
                    trial = due["phase"] == "trial" and last_trial is not None
                    values = reports.get(last_trial) if trial and last_trial else None
                    rng = page_stream(ind.seed, due["step"])
                    answers = [x.model_dump() for x in answer_pages(pages, values, ind, rng)]
                    api("POST", f"/api/participant/surveys/{due['step']}", token=ptok,
                        json={"answers": answers, "key": f"demo-{sid}-{due['step']}"})  # fmt: skip
                    print(f"survey {due['step']}: {[p[0] for p in pages]} answered")
                elif kind == "break":
                    api("POST", f"/api/sessions/{sid}/break-done")
                elif kind == "trial":
                    t0 = time.monotonic()
                    r = api("POST", f"/api/sessions/{sid}/trial/start", json={"start_on": "pedal"})
                    last_trial = r["trial_id"]
                    print(f"trial {last_trial} ({due['label']}, track {due['track']}): waiting for "
                          "the pedal", flush=True)  # fmt: skip
                    while api("GET", f"/api/sessions/{sid}")["phase"] != "idle":
                        time.sleep(0.5)
                    res = api("GET", f"/api/sessions/{sid}")["last_result"]
                    m = res.get("metrics", {})
                    print(f"  ended by {res['ended_by']} after {time.monotonic() - t0:.0f} s: "
                          f"lane error {m.get('lane_keeping_error_m')}, hits "
                          f"{m.get('obstacles_hit')}, accuracy {m.get('detection_accuracy_pct')}, "
                          f"faults {m.get('faults') or 'none'}", flush=True)  # fmt: skip
        (out / "trials.csv").write_text(api("GET", f"/api/exports/{a.study}/trials.csv").text)
        (out / "surveys.csv").write_text(api("GET", f"/api/exports/{a.study}/surveys.csv").text)
        attempts = api("GET", f"/api/sessions/{sid}/attempts")
        (out / "attempts.json").write_text(json.dumps(attempts, indent=2))
        print(f"trials:   {out / 'trials.csv'}")
        print(f"surveys:  {out / 'surveys.csv'}")
        for x in attempts:
            print(f"log:      {out / x['log'] / 'trial.mcap'}  ({x['state']})")
    finally:
        if svc.poll() is None:
            svc.send_signal(signal.SIGTERM)
            try:
                svc.wait(30)
            except subprocess.TimeoutExpired:
                svc.kill()
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc demo", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=None, help="output folder (default runs/demo-<date-time>)")
    ap.add_argument("--study", default="demo")
    ap.add_argument("--port", type=int, default=0, help="the service's port (default: a free one)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    a.out = a.out or time.strftime("runs/demo-%Y%m%d-%H%M%S")
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    return run(a)


if __name__ == "__main__":
    sys.exit(main())
