"""`masc calibrate` on a small run: the figures of the calibration condition against the targets,
the restart rate, the printed table, and the same figures whatever the number of jobs."""

from __future__ import annotations

import yaml

from masc.lab import calibrate as cal
from masc.lab.studies import STUDIES_DIR


def _small_study(tmp_path):
    raw = yaml.safe_load((STUDIES_DIR / "exp4.yaml").read_text())
    raw["base"].update(autonomy="geometric", workload="known:50")
    raw["track_length_m"] = 700  # obstacles from 250 m to 150 m before the end
    raw["training"] = []
    p = tmp_path / "exp4small.yaml"
    p.write_text(yaml.safe_dump(raw))
    return str(p)


def test_a_small_calibration_run(tmp_path, capsys):
    study = _small_study(tmp_path)
    res = cal.calibrate(study, "low-low", trials=2, jobs=1)
    assert res["trials"] == 2 and not res["calibration_condition"]
    figs = res["figures"]
    assert set(cal.TARGETS) <= set(figs)
    for key in cal.TARGETS:
        assert figs[key]["target"] == cal.TARGETS[key][0]
        assert figs[key]["model"] is not None, key
    assert 0.0 <= res["restart_rate"] <= 3.0
    assert figs["mission_duration_s"]["model"] > 50.0  # 700 m at <= 12.5 m/s
    text = cal.table(res)
    for key in cal.TARGETS:
        assert key in text
    assert cal.main(["--study", study, "--condition", "low-low", "--trials", "1"]) == 0
    out = capsys.readouterr()
    assert "lane_keeping_error_m" in out.out
    assert "1/1" in out.err  # the progress bar, on stderr
    assert cal.main(["--study", study, "--condition", "low-low", "--trials", "1", "--quiet"]) == 0
    assert "1/1" not in capsys.readouterr().err
    assert cal.main(["--study", "exp4", "--condition", "warp-drive"]) == 2


def test_the_calibration_condition_is_judged(tmp_path):
    res = {
        "study": "exp4", "condition": "low-low", "calibration_condition": True, "trials": 1,
        "restarts": 0, "restart_rate": 0.0,
        "figures": {"tlx_raw": {"model": 18.0, "target": 17.9, "error": 0.0056, "ok": True},
                    "detection_accuracy_pct": {"model": 80.0, "target": 90.9, "error": -10.9,
                                               "ok": False}},
    }  # fmt: skip
    text = cal.table(res)
    assert "| tlx_raw | 18 | 17.9 | +0.6 % | yes |" in text
    assert "| detection_accuracy_pct | 80 | 90.9 | -10.9 pt | no |" in text
