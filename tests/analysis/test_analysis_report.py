"""End to end: analyze() and the CLI write the tables, figures and an offline HTML report."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from masc_study_samples import make_study, write_trial_log

from analysis import cli, plots
from analysis.data import MEASURES
from analysis.report import analyze

PNG = b"\x89PNG\r\n\x1a\n"
FACTORS = {"speed": ["low", "high"], "urgency": ["low", "high"]}


def _png_ok(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 5000, path
    from PIL import Image

    with Image.open(path) as im:
        assert im.width > 200 and im.height > 200
        assert len(set(im.convert("L").tobytes())) > 10  # not a blank canvas


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("study")
    make_study(d, FACTORS, 5, seed=1, restarted=1, drop=[("sub-04", "high-high")])
    (d / "logs").mkdir()
    write_trial_log(d / "logs" / "a.mcap", "sub-01", "low-low", 0)
    analyze(d, trial_plots="per-condition", progress=None)
    return d


def test_outputs_written(study: Path) -> None:
    for name in ("summary.csv", "summary.md", "anova.csv", "pairwise.csv", "mixed.csv",
                 "report.html", "notes.txt"):  # fmt: skip
        assert (study / name).stat().st_size > 0, name
    summary = pd.read_csv(study / "summary.csv")
    assert summary["measure"].iloc[0] == "lane_keeping_error_m"
    assert [c for c in summary.columns if c.endswith(" mean")] == [
        "low-low mean", "low-high mean", "high-low mean", "high-high mean"
    ]  # fmt: skip
    anova = pd.read_csv(study / "anova.csv")
    assert list(anova.columns[:8]) == [
        "metric", "effect", "F", "df1", "df2", "p", "p_corrected", "effect_size"
    ]  # fmt: skip
    assert not anova[["F", "p", "p_corrected", "effect_size"]].isna().any().any()
    assert "completed" not in set(anova["metric"])  # proportions are not ANOVA'd
    md = (study / "summary.md").read_text()
    assert "| Lane-keeping error (m) |" in md and " ± " in md
    notes = (study / "notes.txt").read_text()
    assert "5 restarted attempt(s) excluded" in notes
    assert "participant sub-04 lacks high-high" in notes
    assert "mixed model" in notes
    meta = json.loads((study / "analysis.json").read_text())
    assert meta["balanced"] is False and meta["participants"] == 5


def test_figures_non_empty(study: Path) -> None:
    figs = sorted((study / "figures").glob("*.png"))
    names = {p.name for p in figs}
    assert {"spider_conditions.png", "spider_speed.png", "spider_urgency.png", "bars.png"} <= names
    assert any(n.startswith("trial_sub-01_low-low") for n in names)
    for p in figs:
        _png_ok(p)
    html = (study / "report.html").read_text()
    for p in figs:
        assert f"figures/{p.name}" in html
    assert "http://" not in html and "https://" not in html


def test_spider_smaller_area_is_better() -> None:
    ms = [MEASURES[k] for k in ("lane_keeping_error_m", "tlx_raw", "detection_accuracy_pct")]
    means = {
        "lane_keeping_error_m": {"good": 0.2, "bad": 0.5, "mid": 0.3},
        "tlx_raw": {"good": 30.0, "bad": 60.0, "mid": 60.0},
        "detection_accuracy_pct": {"good": 90.0, "bad": 60.0, "mid": 75.0},  # higher is better
    }
    r = plots.spider_normalise(means, ms)
    assert r["detection_accuracy_pct"]["good"] == pytest.approx(plots.SPIDER_INNER)
    assert r["detection_accuracy_pct"]["bad"] == pytest.approx(1.0)
    assert r["lane_keeping_error_m"]["mid"] == pytest.approx(0.1 + 0.9 / 3)
    area = {g: plots.polygon_area([r[m.key][g] for m in ms]) for g in ("good", "mid", "bad")}
    assert area["good"] < area["mid"] < area["bad"]


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_study(tmp_path / "d", FACTORS, 4, seed=3, restarted=1, write_study_json=False)
    out = tmp_path / "out"
    rc = cli.main([str(tmp_path / "d"), "--out", str(out), "--include-restarts",
                   "--trial-plots", "none"])  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert f"report: {out / 'report.html'}" in printed
    # factors inferred without study.json; restarts kept as asked
    meta = json.loads((out / "analysis.json").read_text())
    assert meta["factors"] == {"speed": ["high", "low"], "urgency": ["high", "low"]}
    assert "4 restarted attempt(s) included" in (out / "notes.txt").read_text()
    assert not (out / "mixed.csv").exists()  # balanced: no mixed model needed
    assert cli.main([str(tmp_path / "missing")]) == 2


def test_recompute_metrics_from_logs(tmp_path: Path) -> None:
    d = tmp_path / "d"
    df = make_study(d, FACTORS, 3, seed=8)
    write_trial_log(d / "t.mcap", "sub-01", "low-low", 0)
    df["log"] = ""
    df.loc[(df["participant"] == "sub-01") & (df["condition"] == "low-low"), "log"] = "t.mcap"
    df.to_csv(d / "trials.csv", index=False)
    analyze(d, trial_plots="none", recompute_metrics=True, progress=None)
    long = pd.read_csv(d / "summary_long.csv").set_index(["measure", "condition"])
    from masc.lab.metrics import compute_metrics

    m = compute_metrics(d / "t.mcap")
    others = df.loc[(df["condition"] == "low-low") & (df["participant"] != "sub-01"),
                    "mission_duration_s"]  # fmt: skip
    expect = (m["mission_duration_s"] + others.sum()) / 3
    assert long.loc[("mission_duration_s", "low-low"), "mean"] == pytest.approx(expect)


@pytest.mark.browser
def test_report_opens_in_headless_chromium(study: Path) -> None:
    chromium = Path("/usr/bin/chromium")
    if not chromium.exists():
        pytest.skip("Debian chromium not installed (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    external: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(chromium),
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"],
        )  # fmt: skip
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: errors.append(f"failed: {r.url}"))
            page.on(
                "request",
                lambda r: external.append(r.url) if not r.url.startswith("file://") else None,
            )
            page.goto((study / "report.html").as_uri(), wait_until="load")
            assert page.title().startswith("MASC study analysis")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])"
            )
            assert len(images) >= 5
            assert all(done and w > 0 for _, done, w in images), images
            assert page.locator("table").count() >= 3
            assert "Lane-keeping error" in page.inner_text("body")
        finally:
            browser.close()
    assert not errors, errors
    assert not external, external
