"""schemathesis against the experimenter service's OpenAPI: generated requests (valid and not)
to every endpoint, with the experimenter's token, a participant's and none, never get a server
error. The service runs with the in-process executor only (no deployment)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings

from services.experimenter_api.main import Runtime, create_app
from services.experimenter_api.settings import Settings

TOKEN = "fuzz-experimenter-token"
DATA = Path(tempfile.mkdtemp(prefix="masc-fuzz-"))
CFG = Settings(data=DATA, profile=None, supervise=False, token=TOKEN)
APP = create_app(CFG, Runtime(CFG))
_h = {"Authorization": f"Bearer {TOKEN}"}
with TestClient(APP) as _client:
    _client.post("/api/participants", json={"code": "sub-01"}, headers=_h)
    PTOKEN = _client.post(
        "/api/sessions", json={"participant": "sub-01", "study": "exp3"}, headers=_h
    ).json()["participant_token"]

# a simulated session runs whole studies in the background: not a fuzzing target
schema = schemathesis.openapi.from_asgi("/openapi.json", APP).exclude(path_regex=r".*/simulate$")


@pytest.fixture(scope="module", autouse=True)
def _cleanup():
    yield
    shutil.rmtree(DATA, ignore_errors=True)


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error(case):
    """Each generated request with the experimenter's token, a participant's, and the one
    schemathesis made up (bearer tokens of its own, or none)."""
    for token in (TOKEN, PTOKEN, None):
        headers = {"Authorization": f"Bearer {token}"} if token else None
        response = case.call(headers=headers)
        assert response.status_code < 500, (case.method, case.path, token, response.text[:500])
