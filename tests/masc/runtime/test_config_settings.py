"""Command-line settings (`--set FILE.KEY=VALUE`) of the tuning files: parsed against the files,
in force for this process and the processes it starts, recorded by the study runner."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from masc.lab.cli import main as masc_main
from masc.runtime import config
from services.autonomy.nmpc_model import load_nmpc_params


@pytest.fixture
def clean_settings(monkeypatch: pytest.MonkeyPatch):
    # setenv records the variable's state, so it is restored (absent) after the test
    monkeypatch.setenv(config.SETTINGS_ENV, "")
    config.raw_config.cache_clear()
    yield
    config.raw_config.cache_clear()


def test_parse_nests_and_reads_values_as_yaml() -> None:
    got = config.parse_settings(
        ["nmpc.backend=acados", "nmpc.ipopt.max_iter=50", "participant.driver.k_far=12.5"]
    )
    assert got == {
        "nmpc": {"backend": "acados", "ipopt": {"max_iter": 50}},
        "participant": {"driver": {"k_far": 12.5}},
    }


@pytest.mark.parametrize(
    ("item", "says"),
    [
        ("nmpc.backend", "expected FILE.KEY=VALUE"),
        ("backend=acados", "expected FILE.KEY=VALUE"),
        ("nmpcc.backend=acados", "no tuning file config/nmpcc.yaml"),
        ("nmpc.backendd=acados", "nmpc has no key 'backendd'"),
        ("nmpc.ipopt.maxiter=3", "nmpc.ipopt has no key 'maxiter'"),
        ("nmpc.ipopt.max_iter=[1", "is not valid YAML"),
    ],
)
def test_bad_settings_are_clear_errors(item: str, says: str) -> None:
    with pytest.raises(ValueError, match=says.replace("[", r"\[")):
        config.parse_settings([item])


def test_applied_settings_reach_the_params_and_child_processes(clean_settings) -> None:
    assert load_nmpc_params().backend == "ipopt"
    config.apply_settings(config.parse_settings(["nmpc.backend=acados"]))
    assert load_nmpc_params().backend == "acados"
    code = "from services.autonomy.nmpc_model import load_nmpc_params as l; print(l().backend)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "acados"


def test_a_bad_value_is_caught_by_the_params_model(clean_settings) -> None:
    config.apply_settings(config.parse_settings(["nmpc.backend=osqp"]))
    with pytest.raises(ValueError, match="backend"):
        load_nmpc_params()


def test_cli_rejects_a_bad_setting_before_running(clean_settings, tmp_path, capsys) -> None:
    rc = masc_main(["trial", "--set", "nmpc.backendd=acados", "--out", str(tmp_path / "t")])
    assert rc == 2
    assert "nmpc has no key 'backendd'" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_sim_records_its_settings(clean_settings, tmp_path) -> None:
    out = tmp_path / "sim"
    rc = masc_main(
        [
            "sim", "--study", "exp3", "--participants", "1", "--no-training", "--quiet",
            "--autonomy", "geometric", "--max-time-s", "2", "--out", str(out),
            "--set", "participant.driver.k_far=15",
        ]
    )  # fmt: skip
    assert rc == 0
    assert json.loads((out / "sim.json").read_text())["settings"] == {
        "participant": {"driver": {"k_far": 15}}
    }
