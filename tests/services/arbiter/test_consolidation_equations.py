"""Eq. 3.1/3.2/3.4 at the spec's published check values and design intent."""

import itertools
import math

import numpy as np
import pytest

from services.arbiter.consolidation import beta_adaptive, beta_for, beta_modified, dbeta, s1, s2


def test_published_checks():
    assert beta_adaptive(50, 1) == pytest.approx(0.10, abs=0.005)
    assert beta_adaptive(50, 0) == pytest.approx(1.0, abs=0.005)
    for t in np.linspace(0, 1, 21):
        assert beta_adaptive(100, t) == pytest.approx(beta_adaptive(0, t), abs=1e-12)
        assert beta_adaptive(100, t) == pytest.approx(1.0, abs=0.01)


def test_dbeta_checks():
    assert dbeta(50, 0) == pytest.approx(0.4)
    assert dbeta(100, 0) == pytest.approx(0.9)
    for w in (0, 25, 50, 75, 100):
        assert dbeta(w, 1) == pytest.approx(0.0)


def test_sigmoid_midpoints_as_printed():
    # the printed formula puts the s2 midpoints at tau_hat 0.31 (w=50) and 0.45 (w=0/100)
    assert s2(50, 0.31) == pytest.approx(0.5)
    assert s2(100, 0.45) == pytest.approx(0.5)
    assert s2(0, 0.45) == pytest.approx(0.5)


def test_design_intent():
    ts = np.linspace(0, 1, 101)
    for w in (0, 25, 50, 75, 100):
        b = [beta_adaptive(w, t) for t in ts]
        assert all(x >= y - 1e-12 for x, y in itertools.pairwise(b)), "beta falls with torque"
        assert min(b) >= 0.1 - 1e-9
    # the reduction is largest at moderate workload
    assert beta_adaptive(50, 0.8) < beta_adaptive(25, 0.8) < beta_adaptive(0, 0.8)
    assert s1(50) == pytest.approx(0.1, abs=0.001)


def test_modified_exceeds_one_without_clamp():
    assert beta_modified(100, 0.0, 0.0) == pytest.approx(1.9, abs=0.01)
    assert beta_modified(50, 0.0, 1.0) == pytest.approx(beta_adaptive(50, 0.0))


@pytest.mark.parametrize("mode", ["none", "adaptive", "torque-adaptive", "modified"])
def test_every_mode(mode):
    b, fb = beta_for(mode, 50.0, 1.0, 1.0)
    assert math.isfinite(b) and not fb
    if mode == "none":
        assert b == 1.0
    else:
        assert b == pytest.approx(0.1, abs=0.01)
    b_unknown, fb_unknown = beta_for(mode, None, 1.0, None)
    if mode in ("adaptive", "modified"):
        assert (b_unknown, fb_unknown) == (1.0, True)
    else:
        assert not fb_unknown


def test_torque_adaptive_ignores_workload():
    assert beta_for("torque-adaptive", 100.0, 0.8, None)[0] == pytest.approx(beta_adaptive(50, 0.8))


def test_unknown_mode():
    with pytest.raises(ValueError):
        beta_for("bogus", 50.0, 0.0, 1.0)


def test_extreme_torque_no_overflow():
    assert beta_adaptive(50, 1e6) == pytest.approx(0.1, abs=0.001)
    assert beta_adaptive(50, -1e6) == pytest.approx(1.0, abs=0.001)
