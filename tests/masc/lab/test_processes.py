"""The process table (masc/lab/processes.py) and how profiles select from it
(masc/runtime/processes.py): one table, read by everything that starts processes."""

from __future__ import annotations

import importlib

import pytest

from masc.lab.processes import PROCESSES, build_cores, core_entries, entry
from masc.runtime.launcher import Launcher
from masc.runtime.processes import ROLES, Profile, load_profile
from schemas import TOPICS, TrialConfig


def test_every_entry_is_runnable_and_names_are_unique():
    names = [e.name for e in PROCESSES]
    assert len(set(names)) == len(names)
    for e in PROCESSES:
        mod = importlib.import_module(e.module)
        assert hasattr(mod, "build" if e.kind == "core" else "main"), e.module
        assert set(e.roles) <= set(ROLES)


@pytest.mark.parametrize(
    ("driver", "urgency", "expected"),
    [
        ("preview", "none", ["vehicle", "wheel_gateway", "arbiter", "autonomy", "driver",
                             "workload"]),
        ("model", "none", ["vehicle", "wheel_gateway", "arbiter", "autonomy", "participant",
                           "workload"]),
        ("hands-off", "high", ["vehicle", "wheel_gateway", "arbiter", "autonomy", "driver",
                               "workload", "surveillance"]),
    ],
)  # fmt: skip
def test_run_conditions_choose_the_cores(driver, urgency, expected):
    cfg = TrialConfig(driver=driver, urgency=urgency)
    assert [e.name for e in core_entries(cfg)] == expected
    cores = build_cores(cfg)
    # the participant stands for the driver identity on the bus
    assert [c.name for c in cores] == [entry(n).bus_name for n in expected]
    for c in cores:
        for key in c.outputs:
            assert TOPICS[key].may_publish(c.name), (c.name, key)


def test_a_pace_schedule_alone_runs_the_task_and_its_page():
    cfg = TrialConfig(pace_schedule=["high", "low"])
    names = [e.name for e in load_profile("all-in-one").select(PROCESSES, cfg)]
    assert "surveillance" in names and "surveillance_page" in names


def test_profiles_place_processes_by_role(tmp_path):
    prof = Profile.model_validate(
        {
            "name": "two",
            "router": {"listen": ["tcp/127.0.0.1:7447"], "host": "sim"},
            "hosts": {"sim": {"roles": ["sim"]}, "eye": {"roles": ["eye"]}},
            "processes": {"wheel_gateway": {"args": ["--wheel-backend", "g29"]}},
        }
    )
    cfg = TrialConfig()
    assert [e.name for e in prof.select(PROCESSES, cfg, "eye")] == ["workload", "clock"]
    sim = [e.name for e in prof.select(PROCESSES, cfg, "sim")]
    assert "workload" not in sim and "vehicle" in sim
    assert sorted([*sim, "workload"]) == sorted(e.name for e in prof.select(PROCESSES, cfg))
    # the eye host's launcher starts no router and hands the override to the wheel only
    eye = Launcher(prof, PROCESSES, cfg, tmp_path, host="eye")
    eye.start()
    try:
        assert eye.router is None and [p.name for p in eye.procs] == ["workload", "clock"]
    finally:
        eye.stop()
    sim_l = Launcher(prof, PROCESSES, cfg, tmp_path / "s", host="sim")
    argv = sim_l.argv(entry("wheel_gateway"))
    assert argv[-2:] == ["--wheel-backend", "g29"] and "services.wheel_gateway" in argv
    assert "--wheel-backend" not in sim_l.argv(entry("arbiter"))


def test_profile_errors_are_clear():
    with pytest.raises(ValueError, match="no process"):
        Profile.model_validate({"name": "x", "processes": {"vehicel": {}}}).select(
            PROCESSES, TrialConfig()
        )
    with pytest.raises(ValueError, match="router host"):
        Profile.model_validate({"name": "x", "router": {"listen": [], "host": "nope"}})
    with pytest.raises(FileNotFoundError, match="known"):
        load_profile("no-such-profile")
    with pytest.raises(KeyError, match="no host"):
        load_profile("all-in-one").roles_of("eye-host")
