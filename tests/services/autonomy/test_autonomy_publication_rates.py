"""The autonomy core publishes each output at its topic's rate, whatever its own step period."""

import numpy as np
import pytest

from masc.runtime.core import Inputs
from schemas import TOPICS, TrialConfig
from services.autonomy.core import AutonomyCore


def _count(core: AutonomyCore, times: np.ndarray) -> int:
    inp = Inputs(core.inputs, core.deadlines)
    n = 0
    for t in times:
        n += sum(1 for k, _ in core.step(float(t), inp) if k == "autonomy/speed_limit")
    return n


@pytest.mark.parametrize("autonomy", ["geometric", "nmpc"])
def test_speed_limit_at_its_topic_rate(autonomy):
    core = AutonomyCore(TrialConfig(autonomy=autonomy, speed="adaptive"))
    times = np.arange(0, round(4.0 / core.period_s)) * core.period_s  # 4 s of steps
    rate = TOPICS["autonomy/speed_limit"].rate_hz
    assert _count(core, times) == pytest.approx(4.0 * rate, abs=1)


def test_speed_limit_rate_with_real_time_jitter():
    """Steps late by up to half a period (a loaded real-time loop) keep the 10 Hz on average."""
    core = AutonomyCore(TrialConfig(autonomy="nmpc", speed="adaptive"))
    rng = np.random.default_rng(1)
    k = np.arange(0, round(10.0 / core.period_s))
    times = k * core.period_s + rng.uniform(0.0, 0.5 * core.period_s, k.size)
    assert _count(core, times) == pytest.approx(
        10.0 * TOPICS["autonomy/speed_limit"].rate_hz, abs=2
    )
