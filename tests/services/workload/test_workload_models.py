"""Each model learns a separable toy problem; fast scoring equals the libraries'; bundle files."""

from __future__ import annotations

import joblib
import numpy as np
import pytest

from services.workload.models import (
    FeatureSVM,
    GazeHMM,
    ModelBundle,
    Platt,
    RawModels,
    TrajectoryGMM,
    logit,
)
from services.workload.params import load_workload_params


@pytest.fixture(scope="module")
def mp():
    return load_workload_params().models


def _dwell_seq(rng, n, p_switch):
    cur, out = 0, []
    for _ in range(n):
        if rng.random() < p_switch:
            cur = 1 - cur
        out.append(cur if rng.random() > 0.05 else 3)
    return np.array(out, dtype=np.int64)


def test_hmm_separates_slow_and_fast_switching(mp):
    rng = np.random.default_rng(0)
    train = {0: [_dwell_seq(rng, 600, 1 / 300) for _ in range(10)],
             1: [_dwell_seq(rng, 600, 1 / 10) for _ in range(10)]}  # fmt: skip
    hmm = GazeHMM(mp).fit(train)
    test0 = [hmm.score(_dwell_seq(rng, 120, 1 / 300)) for _ in range(40)]
    test1 = [hmm.score(_dwell_seq(rng, 120, 1 / 10)) for _ in range(40)]
    acc = (np.sum(np.array(test0) < 0) + np.sum(np.array(test1) > 0)) / 80
    assert acc >= 0.95
    seq = _dwell_seq(rng, 120, 1 / 10)
    for c in (0, 1):
        assert hmm.loglik(c, seq) == pytest.approx(hmm.hmms[c].score(seq.reshape(-1, 1)))


def test_svm_separates_blobs_and_fast_path_matches(mp):
    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal(0, 1, (200, 4)), rng.normal(2.5, 1, (200, 4))])
    y = np.r_[np.zeros(200), np.ones(200)].astype(int)
    svm = FeatureSVM(mp).fit(X, y)
    Xt = np.vstack([rng.normal(0, 1, (100, 4)), rng.normal(2.5, 1, (100, 4))])
    yt = np.r_[np.zeros(100), np.ones(100)]
    s = svm.score_many(Xt)
    assert np.mean((s > 0) == yt) >= 0.95
    np.testing.assert_allclose(s, svm.pipe.decision_function(Xt), rtol=1e-9, atol=1e-9)


def test_svm_support_vector_norms_kept_give_the_per_window_values(mp):
    """|sv|^2 is computed once: scores equal the formula evaluated afresh, bit for bit, also
    for a model unpickled without the kept norms (a bundle saved before they were kept)."""
    import pickle

    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(0, 1, (150, 4)), rng.normal(2.0, 1, (150, 4))])
    svm = FeatureSVM(mp).fit(X, np.r_[np.zeros(150), np.ones(150)].astype(int))
    mean, scale, sv, coef, bg = svm._fast
    for x in rng.normal(1.0, 1.5, (50, 4)):
        z = (np.atleast_2d(x) - mean) / scale
        d2 = np.sum(z * z, axis=1)[:, None] + np.sum(sv * sv, axis=1)[None, :] - 2.0 * z @ sv.T
        ref = float((np.exp(-bg[1] * np.maximum(d2, 0.0)) @ coef + bg[0])[0])
        assert svm.score(x) == ref
    assert "_sv_sq_cache" in svm.__dict__
    again = pickle.loads(pickle.dumps(svm))
    assert "_sv_sq_cache" not in again.__dict__
    assert again.score(X[0]) == svm.score(X[0])


@pytest.mark.parametrize("cov", ["full", "diag"])
def test_gmm_separates_trajectories_and_fast_path_matches(mp, cov):
    mp = mp.model_copy(update={"gmm_covariance": cov})
    rng = np.random.default_rng(2)
    rows = {0: rng.normal([0.3, 0.4, 0, 0, -1.2], 0.1, (400, 5)),
            1: rng.normal([0.7, 0.4, 8, 0, -1.6], 0.1, (400, 5))}  # fmt: skip
    gmm = TrajectoryGMM(mp).fit(rows)
    lo = [gmm.score(rng.normal([0.3, 0.4, 0, 0, -1.2], 0.1, (3, 5))) for _ in range(30)]
    hi = [gmm.score(rng.normal([0.7, 0.4, 8, 0, -1.6], 0.1, (3, 5))) for _ in range(30)]
    assert max(lo) < 0 < min(hi)
    X = rng.normal(0.5, 0.5, (20, 5))
    for c in (0, 1):
        np.testing.assert_allclose(gmm.score_samples(c, X), gmm.gmms[c].score_samples(X), rtol=1e-8)


def test_platt_calibration():
    rng = np.random.default_rng(3)
    s = np.r_[rng.normal(-2, 1, 2000), rng.normal(2, 1, 2000)]
    y = np.r_[np.zeros(2000), np.ones(2000)].astype(int)
    cal = Platt.fit(s, y)
    # equal-variance Gaussians: true log-odds = 4 * s -> slope 4, intercept 0
    assert cal.a == pytest.approx(4.0, rel=0.15)
    assert abs(cal.b) < 0.2
    assert cal(0.0) == pytest.approx(0.5, abs=0.05)


def _bundle():
    return ModelBundle(
        feature_hash="abc", models=RawModels(), calibrators={"svm_pupil": Platt(2.0, 0.0)},
        fusion_weights={"svm_pupil": 1.0}, fusion_bias=0.0, train_base_rate=0.5,
        min_valid_fraction=0.3,
    )  # fmt: skip


def test_fusion_is_bayes_rule_with_weights():
    b = _bundle()
    b.calibrators["hmm_gaze"] = Platt()
    b.fusion_weights = {"svm_pupil": 1.0, "hmm_gaze": 1.0}
    lo = b.fused_logit({"svm_pupil": 0.8, "hmm_gaze": 0.7}, prior_high=0.5)
    assert lo == pytest.approx(logit(0.8) + logit(0.7))
    # a prior of 0.2 shifts the log-odds by logit(0.2)
    assert b.fused_logit({"svm_pupil": 0.8}, 0.2) == pytest.approx(logit(0.8) + logit(0.2))


def test_bundle_roundtrip_and_refusals(tmp_path):
    p = _bundle().save(tmp_path / "m.joblib")
    b = ModelBundle.load(p, expected_hash="abc")
    assert b.calibrators["svm_pupil"].a == 2.0
    with pytest.raises(ValueError, match="feature config"):
        ModelBundle.load(p, expected_hash="other")
    joblib.dump({"format": "something-else"}, tmp_path / "x.joblib")
    with pytest.raises(ValueError, match="not a masc-workload-bundle"):
        ModelBundle.load(tmp_path / "x.joblib")
    joblib.dump({"format": "masc-workload-bundle", "version": 999}, tmp_path / "v.joblib")
    with pytest.raises(ValueError, match="version"):
        ModelBundle.load(tmp_path / "v.joblib")
    with pytest.raises(FileNotFoundError):
        ModelBundle.load(tmp_path / "missing.joblib")
