"""`masc demo` (`make demo`): the short preset session runs end to end through the experimenter
service in real time and leaves trials.csv, surveys.csv and every attempt's log."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from masc.runtime.mcaplog import is_finished


@pytest.mark.bus
@pytest.mark.slow
def test_demo_session_runs_to_the_end(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run([sys.executable, "-m", "masc.lab.demo", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)  # fmt: skip
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "session done: completed" in r.stdout
    from services.display import url

    assert f"driver view:          {url()}" in r.stdout
    with (out / "trials.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [row["condition"] for row in rows] == ["none", "modified"]
    for row in rows:
        assert row["tlx_raw"] and row["trust_scale"]
        assert is_finished(out / row["log"])
        assert (out / row["log"]).with_name("metrics.json").exists()
    with (out / "surveys.csv").open() as fh:
        surveys = {row["survey"] for row in csv.DictReader(fh)}
    assert surveys == {"demographics", "ssq", "nasa_tlx", "trust_scale"}
    attempts = json.loads((out / "attempts.json").read_text())
    assert all(a["state"] == "kept" for a in attempts)
