"""The lab profile: each host role runs its share of the process table, one router (on the sim
host), the other hosts connect to it (the profile's address or `--connect`), and each process
learns its host and roles from the launcher."""

from __future__ import annotations

import sys

import pytest

from masc.lab.processes import PROCESSES
from masc.runtime.launcher import Launcher, Proc, local_endpoint, tcp_reachable
from masc.runtime.processes import load_profile
from schemas import TrialConfig


@pytest.fixture
def lab():
    return load_profile("lab")


def names(profile, host, cfg=None):
    return {e.name for e in profile.select(PROCESSES, cfg, host)}


def test_each_role_runs_its_share(lab):
    assert names(lab, "sim") == {
        "vehicle", "wheel_gateway", "arbiter", "autonomy", "driver", "participant",
        "surveillance", "recorder", "surveillance_page", "display", "clock",
    }  # fmt: skip
    assert names(lab, "eye") == {"eyes", "workload", "clock"}
    assert names(lab, "experimenter") == {"foxglove_bridge", "clock"}
    # a person's trial with the task: the tracker runs on the eye host, nothing simulated
    person = TrialConfig(driver="human", workload="estimator", urgency="high")
    assert names(lab, "eye", person) == {"eyes", "workload", "clock"}
    assert "participant" not in names(lab, "sim", person)
    every = set().union(*(names(lab, h) for h in lab.hosts))
    assert every == {e.name for e in PROCESSES}, "every process has a host"


def test_all_in_one_runs_the_tracker_for_a_person():
    one = load_profile("all-in-one")
    assert "eyes" in names(one, None, TrialConfig(driver="human"))
    assert "eyes" not in names(one, None, TrialConfig(driver="model"))


def test_one_router_on_the_sim_host(lab, tmp_path):
    sim = Launcher(lab, PROCESSES, None, tmp_path, host="sim")
    assert sim.run_router and sim.bus_args.connect == ["tcp/127.0.0.1:7447"]
    eye = Launcher(lab, PROCESSES, None, tmp_path, host="eye")
    assert not eye.run_router and eye.bus_args.connect == ["tcp/masc-sim.lab:7447"]
    eye = Launcher(lab, PROCESSES, None, tmp_path, host="eye", connect=["tcp/10.1.2.3:7447"])
    assert eye.bus_args.connect == ["tcp/10.1.2.3:7447"]
    # the router under a unit of its own: the sim host's supervisor connects to it
    sim = Launcher(lab, PROCESSES, None, tmp_path, host="sim", run_router=False)
    assert not sim.run_router and sim.bus_args.connect == ["tcp/127.0.0.1:7447"]
    with pytest.raises(KeyError, match="no host"):
        Launcher(lab, PROCESSES, None, tmp_path, host="kitchen")


def test_processes_learn_their_host(lab, tmp_path):
    eye = Launcher(lab, PROCESSES, None, tmp_path, host="eye")
    eye.logs.mkdir(parents=True)
    out = tmp_path / "env.txt"
    env = "os.environ['MASC_HOST'] + ' ' + os.environ['MASC_ROLES']"
    code = f"import os; open({str(out)!r}, 'w').write({env})"
    p = Proc("probe", [sys.executable, "-c", code], tmp_path / "probe.log")
    eye._spawn(p)
    assert p.popen is not None and p.popen.wait(10) == 0
    assert out.read_text() == "eye eye"


def test_endpoints():
    assert local_endpoint("tcp/0.0.0.0:7447") == "tcp/127.0.0.1:7447"
    assert local_endpoint("tcp/10.0.0.1:7447") == "tcp/10.0.0.1:7447"
    assert "refused" in (tcp_reachable("tcp/127.0.0.1:1") or "").lower()
