"""End to end on simulated participants: train on some, evaluate on held-out others."""

from __future__ import annotations

import pytest

from masc.lab.workload_cli import main
from masc.lab.workload_sim import evaluate_simulated, load_simulation_params
from services.workload.models import MODEL_NAMES, ModelBundle
from services.workload.params import feature_hash, load_workload_params
from world.screen import load_layout


@pytest.mark.slow
def test_fusion_at_least_as_good_as_best_single_model():
    rep = evaluate_simulated(8, seed=3, sim=load_simulation_params({"block_s": 40.0}))
    sc = rep["scores"]
    assert rep["held_out"] == 4
    assert set(MODEL_NAMES) <= set(sc)
    best_single = max(sc[n]["f1"] for n in MODEL_NAMES)
    assert sc["fused"]["f1"] >= best_single
    assert sc["fused"]["f1"] > 0.7


@pytest.mark.slow
def test_train_command_writes_a_loadable_versioned_file(tmp_path, capsys):
    out = tmp_path / "m.joblib"
    assert (
        main(["train", "--simulated", "--participants", "3", "--seed", "2", "--out", str(out)]) == 0
    )
    h = feature_hash(load_workload_params().features, load_layout().model_dump())
    b = ModelBundle.load(out, expected_hash=h)
    assert b.meta["participants"] == 3 and set(b.names) == set(MODEL_NAMES)
    assert str(out) in capsys.readouterr().out
