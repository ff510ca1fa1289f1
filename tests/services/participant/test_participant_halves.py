"""The simulated participant answers per-half surveys from what it experienced in each half."""

from __future__ import annotations

import numpy as np
import pytest

from masc.lab.trial import run_inprocess
from schemas import TrialConfig
from services.participant.core import ParticipantCore
from services.participant.experience import answer_pages
from services.participant.params import Individual, load_participant_params


@pytest.fixture(scope="module")
def driven(tmp_path_factory):
    cfg = TrialConfig(
        track="gen:5:800", driver="model", autonomy="geometric", speed="constant",
        workload="known:50", obstacles=False, pace_schedule=["high", "low"], urgency="high",
        max_time_s=150.0,
    )  # fmt: skip
    core = ParticipantCore(cfg)
    from masc.lab.processes import build_core, core_entries

    entries = core_entries(cfg)
    cores = [core if e.name == "participant" else build_core(e.name, cfg) for e in entries]
    run_inprocess(cfg, tmp_path_factory.mktemp("halves") / "t", cores=cores)
    return core


def test_halves_split_the_trial(driven):
    h1, h2 = driven.exp_halves
    assert h1.t_s + h2.t_s == pytest.approx(driven.exp.t_s)
    assert h1.sets_seen + h2.sets_seen == driven.attention.sets_seen
    # 1.5 s sets in the first half are missed, 6.5 s sets in the second hardly
    assert h1.sets_missed > h2.sets_missed


def test_per_half_pages_are_answered_from_their_half(driven):
    values = driven.survey()
    assert {"h1.workload_scale", "h2.workload_scale", "h1.trust_scale"} <= set(values)
    assert values["h1.tlx_raw"] != values["h2.tlx_raw"]
    ind = Individual.draw(load_participant_params(), "default", 0)
    pages = [("workload_scale", 1, False), ("workload_scale", 2, False)]
    pages.append(("trust_scale", None, False))
    a1, a2, t = answer_pages(pages, values, ind, np.random.default_rng(0))
    assert (a1.half, a2.half, t.half) == (1, 2, None)
    assert a1.answers["workload"] == values["h1.workload_scale"]
    assert a2.answers["workload"] == values["h2.workload_scale"]
    assert t.answers["trust"] == values["trust_scale"]
