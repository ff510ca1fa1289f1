"""The command line: one table of subcommands, trial flags generated from TrialConfig (choices
from its Literals, help from its descriptions), and every --json output one JSON object."""

from __future__ import annotations

import json
import subprocess
import sys
import typing

import pytest

from masc.lab import cli
from masc.lab.cliargs import choices_of
from schemas import TrialConfig


def test_every_trial_field_has_its_generated_flag():
    import argparse

    p = argparse.ArgumentParser()
    cli._trial_args(p)
    flags = {a.dest: a for a in p._actions}
    for name, f in TrialConfig.model_fields.items():
        if name in ("t0_mono_ns", "task_only"):
            continue
        act = flags[name]
        assert act.help.startswith(f.description), name
        if typing.get_origin(f.annotation) is typing.Literal:
            assert list(act.choices) == choices_of(TrialConfig, name)
    assert flags["consolidation"].choices == ["none", "adaptive", "torque-adaptive", "modified"]


def test_flags_make_the_config():
    import argparse

    p = argparse.ArgumentParser()
    cli._trial_args(p)
    argv = ["--track", "gen:3:600", "--no-obstacles", "--pace-schedule", "high,low",
            "--bias-m", "0.8", "--autonomy", "geometric", "--trial-id", "x1"]  # fmt: skip
    a = p.parse_args(argv)
    cfg = cli.config_from_args(a)
    assert (cfg.track, cfg.obstacles, cfg.pace_schedule, cfg.bias_m) == (
        "gen:3:600", False, ["high", "low"], 0.8)  # fmt: skip
    assert cfg.urgency == "high"  # a schedule implies the task's urgency
    with pytest.raises(SystemExit):
        p.parse_args(["--pace-schedule", "high,fast"])
    with pytest.raises(SystemExit):
        p.parse_args(["--driver", "robot"])


def test_one_table_of_commands(capsys):
    assert cli.main([]) == 2
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert f"  {name} " in out
    assert cli.main(["nope"]) == 2


@pytest.mark.parametrize(
    "argv",
    [["study", "schedule", "exp3", "--participants", "3", "--json"],
     ["bench", "trial", "--json"]],
)  # fmt: skip
def test_json_output_is_one_object(argv):
    r = subprocess.run([sys.executable, "-m", "masc.lab.cli", *argv], capture_output=True,
                       text=True, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert isinstance(json.loads(r.stdout), dict)
