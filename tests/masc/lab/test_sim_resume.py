"""`masc sim` killed in the middle of a study and resumed gives the rows of an uninterrupted run;
trials.csv grows row by row while it runs."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ARGS = ["--study", "exp3", "--participants", "2", "--seed", "4", "--max-time-s", "12",
        "--autonomy", "geometric", "--workload", "known:50", "--no-training",
        "--quiet"]  # fmt: skip


def _sim(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "masc.lab.sim", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _last_event(out: Path) -> dict | None:
    last = None
    for j in sorted((out / "journal").glob("*.jsonl")):
        lines = [x for x in j.read_text().splitlines() if x.strip()]
        if lines:
            last = json.loads(lines[-1])
    return last


def _attempt_under_way(out: Path) -> bool:
    """The last journal event begins an attempt and that attempt's log folder is there (the
    folder a resume moves aside)."""
    ev = _last_event(out)
    return ev is not None and ev["e"] == "begin" and any((out / "logs").glob(f"*/{ev['trial']}"))


@pytest.mark.slow
def test_killed_and_resumed_gives_the_rows_of_an_uninterrupted_run(tmp_path):
    whole = tmp_path / "whole"
    p = _sim(*ARGS, "--out", str(whole))
    assert p.wait(600) == 0, p.stderr.read() if p.stderr else ""

    cut = tmp_path / "cut"
    p = _sim(*ARGS, "--out", str(cut))
    # kill it hard while an attempt of the second participant's first trials is under way
    deadline = time.monotonic() + 300
    grew = False
    while time.monotonic() < deadline:
        if (cut / "trials.csv").exists() and len(_rows(cut / "trials.csv")) >= 3:
            grew = True  # rows appear one by one while the study runs
            if _attempt_under_way(cut):
                break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    assert grew, "trials.csv did not grow row by row"
    n_before = len(_rows(cut / "trials.csv"))
    assert 3 <= n_before < 8

    # the same output folder again without --resume is refused (nothing overwritten)
    again = _sim(*ARGS, "--out", str(cut))
    assert again.wait(60) == 2 and "--resume" in (again.stderr.read() if again.stderr else "")

    r = _sim("--resume", str(cut), "--quiet")
    assert r.wait(600) == 0, r.stderr.read() if r.stderr else ""
    got, want = _rows(cut / "trials.csv"), _rows(whole / "trials.csv")
    assert len(got) == len(want) == 8
    assert got == want
    # the attempt it was killed in was moved aside, not overwritten
    assert len(list((cut / "logs").rglob("*.partial1"))) == 1
