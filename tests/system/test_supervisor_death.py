"""The supervisor killed with SIGKILL in the middle of a trial (nothing of it runs: no handler,
no cleanup): the parent-death signal stops every process it started, the wheel gateway puts the
force-feedback torque to zero on its way out within the watchdog budget (the G29 effect length,
100 ms), and no process is left behind. The router is the lab's own here (another host of the
profile), so the wheel's last word can be watched on the bus (`masc bench faults` measures the
same)."""

from __future__ import annotations

import pytest

from masc.lab.fault_bench import supervisor_death
from masc.runtime.config import load_params
from services.wheel_gateway.params import WheelGatewayParams

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def test_supervisor_sigkill_zeroes_torque_and_leaves_no_orphan(tmp_path):
    budget_s = load_params("wheel_gateway", WheelGatewayParams).envelope.output_lapse_s
    res = supervisor_death(tmp_path)
    assert res["processes"] >= 6, res
    assert res["ended_at_zero"], "the wheel's last state: torque zero, motor released"
    assert res["torque_after_kill_s"] <= budget_s, res
    assert not res["left_behind"], f"processes left behind: {res['left_behind']}"
