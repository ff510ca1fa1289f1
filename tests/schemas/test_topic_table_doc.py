"""schemas/README.md holds the topic table generated from schemas/topics.py (python -m
schemas.doc), and the cores' periods are the rates of their outputs in that table."""

from __future__ import annotations

from masc.lab.processes import build_cores
from schemas import TOPICS, TrialConfig
from schemas.doc import README, rendered, topic_table


def test_readme_holds_the_generated_table():
    text = README.read_text()
    assert text == rendered(text), "run: python -m schemas.doc"
    for key in TOPICS:
        assert f"| `{key}` |" in topic_table()


def test_periodic_cores_run_at_their_outputs_rate():
    cfg = TrialConfig(driver="model", urgency="high", autonomy="geometric")
    for core in build_cores(cfg):
        periodic = [TOPICS[k] for k in core.outputs if TOPICS[k].rate_hz >= 10.0]
        if core.name in ("autonomy", "surveillance"):
            continue  # a planner tick and a task clock of their own; outputs at their own rates
        assert periodic, core.name
        assert core.period_s == min(s.period_s for s in periodic), core.name
