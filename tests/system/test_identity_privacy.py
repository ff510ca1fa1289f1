"""A made-up identity entered at consent is found nowhere but the identity store: not in the main
store, the MCAP logs, the metrics, the exports, the service's logs (access log included) or any
file name."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

from masc.runtime.bus import free_port

NAME = "Zebulon Quirinius-Marwick"
EMAIL = "zebulon.q@example.org"
TOKEN = "privacy-test-token"


@pytest.mark.bus
@pytest.mark.slow
def test_identity_only_in_the_identity_store(tmp_path):
    data = tmp_path / "lab"
    data.mkdir()
    (data / "experimenter.token").write_text(TOKEN)
    port, router = free_port(), free_port()
    env = {
        **os.environ,
        "MASC_CONFIG_SET": f'{{"surveillance": {{"page": {{"port": {free_port()}}}}}}}',
    }
    log = tmp_path / "service.out"
    with log.open("wb") as fh:
        svc = subprocess.Popen(
            [sys.executable, "-m", "services.experimenter_api.main", "--data", str(data),
             "--port", str(port), "--router-port", str(router)],
            stdout=fh, stderr=subprocess.STDOUT, env=env,
        )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    h = {"Authorization": f"Bearer {TOKEN}"}
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                httpx.get(url + "/api/health", timeout=1)
                break
            except httpx.HTTPError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        study = {
            "name": "priv", "participants": 1,
            "base": {"autonomy": "geometric", "workload": "known:50", "max_time_s": 6.0},
            "factors": [{"name": "c", "levels": [
                {"id": "none", "set": {"consolidation": "none"}},
                {"id": "ad", "set": {"consolidation": "adaptive"}}]}],
            "latin_square": {"size": 2}, "tracks": ["1"], "surveys": ["trust_scale"],
            "session": {"ssq": {"before": False, "after": False}, "wheel_setup": False},
        }  # fmt: skip
        assert httpx.post(url + "/api/studies", json=study, headers=h).status_code == 201
        code = httpx.post(url + "/api/participants", json={}, headers=h).json()["code"]
        r = httpx.put(url + f"/api/participants/{code}/identity", headers=h,
                      json={"name": NAME, "email": EMAIL})  # fmt: skip
        assert r.status_code == 204
        body = {"participant": code, "study": "priv", "kind": "simulated"}
        s = httpx.post(url + "/api/sessions", json=body, headers=h).json()
        p = {"Authorization": f"Bearer {s['participant_token']}"}
        r = httpx.post(url + "/api/participant/consent", json={"agree": True, "name": NAME},
                       headers=p)  # fmt: skip
        assert r.status_code == 200
        demo = {"key": "demo-key-1", "answers": [
            {"survey": "demographics", "answers": {"age": 41, "driving_years": 20}}]}  # fmt: skip
        assert httpx.post(url + "/api/participant/surveys/demographics", json=demo,
                          headers=p).status_code == 200  # fmt: skip
        r = httpx.post(url + f"/api/sessions/{s['id']}/trial/start", json={"start_on": "auto"},
                       headers=h, timeout=30)  # fmt: skip
        assert r.status_code == 202, r.text
        deadline = time.monotonic() + 120
        while httpx.get(url + f"/api/sessions/{s['id']}", headers=h).json()["phase"] != "idle":
            assert time.monotonic() < deadline
            time.sleep(0.5)
        exports = [
            httpx.get(url + "/api/exports/priv/trials.csv", headers=h).text,
            httpx.get(url + "/api/exports/priv/surveys.csv", headers=h).text,
            httpx.get(url + "/api/participants", headers=h).text,
            httpx.get(url + f"/api/sessions/{s['id']}/events", headers=h).text,
            httpx.get(url + f"/api/sessions/{s['id']}/attempts", headers=h).text,
        ]
    finally:
        svc.send_signal(signal.SIGTERM)
        svc.wait(30)
    logs = list(data.rglob("trial.mcap"))
    assert logs, "an attempt was recorded"
    found = []
    for path in [*data.rglob("*"), log]:
        for secret in (NAME, EMAIL, "Zebulon", "Quirinius"):
            if secret.lower() in str(path).lower():
                found.append(f"file name {path}")
        if path.is_file() and path.name not in ("identity.sqlite",):
            blob = path.read_bytes()
            for secret in (NAME, EMAIL, "Zebulon", "Quirinius"):
                if secret.encode() in blob:
                    found.append(f"{path}: {secret}")
    for text in exports:
        assert "Zebulon" not in text and EMAIL not in text
    assert not found, found
    ident = (data / "identity.sqlite").read_bytes()
    assert NAME.encode() in ident or b"Zebulon" in ident  # it is kept where it belongs
    assert "GET /api/" in log.read_text()  # the access log was written (and holds no name)
