"""``masc analyze DIR``: tables, statistics, figures and an offline HTML report of a study.

Outputs (in ``out``, default DIR): ``summary.csv`` (measures x conditions: mean, se, n),
``summary_long.csv``, ``summary.md``, ``anova.csv``, ``pairwise.csv``, ``mixed.csv`` (when the
data are unbalanced), ``notes.txt``, ``figures/*.png`` and ``report.html`` (docs/analysis.md).
"""

from __future__ import annotations

import html
import itertools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from masc.lab.metrics import METRIC_KEYS, TEXT_KEYS, compute_metrics
from masc.runtime import mcaplog

from . import plots, stats
from .data import MEASURES, TrialData, load_trials

TrialPlots = Literal["none", "per-condition", "all"]


def find_logs(data: TrialData, directory: Path) -> dict[int, Path]:
    """Row index -> trial log. From the ``log`` column (relative to DIR) if present, else by
    matching the ``participant``/``condition``/``trial_index`` metadata of every MCAP under DIR."""
    df = data.df
    out: dict[int, Path] = {}
    if "log" in df.columns:
        for i, v in df["log"].items():
            if isinstance(v, str) and v:
                p = Path(v)
                p = p if p.is_absolute() else directory / p
                if p.exists():
                    out[int(i)] = p
        return out
    index: dict[tuple[str, str, str], Path] = {}
    for p in sorted(directory.rglob("*.mcap")):
        try:
            md = mcaplog.read_metadata(p)
        except OSError:
            continue
        if "participant" in md and "condition" in md:
            index[(md["participant"], md["condition"], md.get("trial_index", ""))] = p
            index.setdefault((md["participant"], md["condition"], ""), p)
    for i, r in df.iterrows():
        ti = "" if "trial_index" not in df.columns else str(r["trial_index"])
        key = (str(r["participant"]), str(r["condition"]), ti)
        hit = index.get(key) or index.get((key[0], key[1], ""))
        if hit is not None:
            out[int(i)] = hit
    return out


def _recompute(data: TrialData, logs: dict[int, Path], say: Callable[[str], None]) -> None:
    """Replace the metrics columns by metrics recomputed from the logs (one code path)."""
    for n, (i, p) in enumerate(sorted(logs.items()), 1):
        m = compute_metrics(p)
        for k in METRIC_KEYS:
            v = m[k]
            if k in TEXT_KEYS:
                data.df.loc[i, k] = "" if v is None else str(v)
            else:
                data.df.loc[i, k] = np.nan if v is None else float(v)
        if n % 20 == 0:
            say(f"  recomputed metrics of {n}/{len(logs)} logs")
    present = {k for k in data.df.columns if k in MEASURES and data.df[k].notna().any()}
    have = {m.key for m in data.measures}
    data.measures = [m for m in data.measures if m.key in present] + [
        MEASURES[k] for k in MEASURES if k in present and k not in have
    ]


def _spiders(data: TrialData, long: pd.DataFrame, fig_dir: Path) -> list[tuple[str, str]]:
    """Spider plots: all conditions, each factor's levels (marginal means), and per scheme
    within each combination of the other factors when study.json names scheme factors."""
    measures = [
        m
        for m in data.measures
        if not m.binary
        and m.kind != "bookkeeping"
        and long.loc[long["measure"] == m.key, "mean"].notna().all()
        and long.loc[long["measure"] == m.key, "mean"].nunique() > 1  # a tie says nothing
    ]
    if len(measures) < 3:
        return []
    figs: list[tuple[str, str]] = []

    def means_by(groupcol: str, sub: pd.DataFrame | None = None) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        for m in measures:
            cm = stats.cell_means(data, m.key)
            if sub is not None:
                cm = cm.loc[cm["condition"].isin(sub["condition"])]
            pm = cm.groupby(["participant", groupcol])[m.key].mean().reset_index()
            out[m.key] = pm.groupby(groupcol)[m.key].mean().to_dict()
        return out

    name = "spider_conditions.png"
    plots.spider_plot(
        means_by("condition"), measures, data.conditions, fig_dir / name, "All conditions"
    )
    figs.append((f"figures/{name}", "Spider plot of every condition (smaller area is better)"))
    if len(data.factors) > 1:
        for f in data.factors:
            name = f"spider_{_safe(f)}.png"
            plots.spider_plot(
                means_by(f), measures, data.levels[f], fig_dir / name, f"By {f} (marginal means)"
            )
            figs.append((f"figures/{name}", f"Spider plot by {f} (marginal means)"))
    schemes = [f for f in data.study.scheme_factors if f in data.factors]
    others = [f for f in data.factors if f not in schemes]
    if schemes and others:
        first = data.df.groupby("condition")[data.factors].first().reset_index()
        first["scheme"] = first[schemes].astype(str).agg(" / ".join, axis=1)
        for combo in itertools.product(*(data.levels[f] for f in others)):
            sub = first
            for f, lv in zip(others, combo, strict=True):
                sub = sub.loc[sub[f] == lv]
            if len(sub) < 2:
                continue
            d = data.df.merge(sub[["condition", "scheme"]], on="condition")
            local = TrialData(
                d, data.factors, data.levels, list(sub["condition"]), measures, data.study
            )
            mm: dict[str, dict[str, float]] = {}
            for m in measures:
                cm = stats.cell_means(local, m.key).merge(sub[["condition", "scheme"]])
                mm[m.key] = cm.groupby("scheme")[m.key].mean().to_dict()
            label = ", ".join(f"{f}={lv}" for f, lv in zip(others, combo, strict=True))
            name = f"spider_schemes_{_safe(label)}.png"
            plots.spider_plot(mm, measures, list(sub["scheme"]), fig_dir / name, label)
            figs.append((f"figures/{name}", f"Schemes at {label}"))
    return figs


def _safe(s: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in s)[:80]


def _table_html(df: pd.DataFrame, bold_col: str | None = None) -> str:
    if df.empty:
        return "<p><em>none</em></p>"
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = []
    for _, r in df.iterrows():
        strong = bool(bold_col and r.get(bold_col) is True)
        cells = []
        for c in df.columns:
            v = r[c]
            txt = stats.fmt(float(v), 4) if isinstance(v, float | np.floating) else str(v)
            cells.append(
                f"<td>{'<b>' if strong else ''}{html.escape(txt)}{'</b>' if strong else ''}</td>"
            )
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _summary_html(data: TrialData, long: pd.DataFrame) -> str:
    head = "<th>Measure</th>" + "".join(f"<th>{html.escape(c)}</th>" for c in data.conditions)
    rows = []
    for f in data.factors:
        cells = "".join(
            f"<td><em>{html.escape(data.condition_levels(c)[f])}</em></td>" for c in data.conditions
        )
        rows.append(f"<tr><td><em>{html.escape(f)}</em></td>{cells}</tr>")
    for m in data.measures:
        sub = long.loc[long["measure"] == m.key].set_index("condition")
        label = f"{m.label} ({m.unit})" if m.unit else m.label
        cells = "".join(
            f"<td>{stats.fmt_mean_se(sub.loc[c, 'mean'], sub.loc[c, 'se'])}"
            f" <small>(n={int(sub.loc[c, 'n'])})</small></td>"
            for c in data.conditions
        )
        rows.append(f"<tr><td>{html.escape(label)}</td>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em;max-width:1400px;
color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.85em}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}
figure{display:inline-block;margin:0.5em;vertical-align:top}
figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.8em;color:#555;max-width:640px}
.note{background:#fff8e0;border-left:4px solid #e0b000;padding:4px 10px;margin:4px 0}
nav a{margin-right:1em}
"""


def _write_html(
    out: Path,
    title: str,
    data: TrialData,
    long: pd.DataFrame,
    anova: pd.DataFrame,
    pairwise: pd.DataFrame,
    mixed: pd.DataFrame,
    notes: list[str],
    figures: dict[str, list[tuple[str, str]]],
    files: list[str],
) -> Path:
    def figs(key: str, width: int) -> str:
        items = figures.get(key, [])
        if not items:
            return "<p><em>none</em></p>"
        return "".join(
            f'<figure><a href="{html.escape(src)}"><img src="{html.escape(src)}" '
            f'alt="{html.escape(cap)}" width="{width}"></a>'
            f"<figcaption>{html.escape(cap)}</figcaption></figure>"
            for src, cap in items
        )

    sig = pairwise.loc[pairwise["p_corrected"] < stats.ALPHA] if not pairwise.empty else pairwise
    design = ", ".join(f"{f} ({', '.join(data.levels[f])})" for f in data.factors) or "none"
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        "<nav><a href='#data'>Data</a><a href='#summary'>Summary</a><a href='#anova'>ANOVA</a>"
        "<a href='#pairwise'>Pairwise</a><a href='#mixed'>Mixed model</a>"
        "<a href='#spider'>Spider plots</a><a href='#bars'>Bar charts</a>"
        "<a href='#trials'>Trials</a><a href='#files'>Files</a></nav>",
        "<h2 id='data'>Data</h2>",
        f"<p>{len(data.participants)} participants, {len(data.df)} trials "
        f"({data.n_rows_read} rows read), {len(data.conditions)} conditions. "
        f"Within-subject factors: {html.escape(design)}.</p>",
        "".join(f"<p class='note'>{html.escape(n)}</p>" for n in notes),
        "<h2 id='summary'>Mean ± standard error per condition</h2>",
        _summary_html(data, long),
        "<h2 id='anova'>Repeated-measures ANOVA</h2>",
        "<p>p_corrected: Greenhouse-Geisser; effect size: partial eta squared; rows with "
        f"p_corrected &lt; {stats.ALPHA} in bold.</p>",
        _table_html(anova, "significant"),
        "<h2 id='pairwise'>Pairwise comparisons</h2>",
        f"<p>Paired t-tests, Holm-corrected per metric and contrast; {len(sig)} of "
        f"{len(pairwise)} with p_corrected &lt; {stats.ALPHA} shown (all in "
        "<a href='pairwise.csv'>pairwise.csv</a>).</p>",
        _table_html(sig),
        "<h2 id='mixed'>Linear mixed model (unbalanced data)</h2>",
        _table_html(mixed)
        if not mixed.empty
        else "<p><em>not needed: every participant has every condition</em></p>",
        "<h2 id='spider'>Spider plots</h2>",
        "<p>Each axis spans the condition means: best at the inner ring, worst at the outer; "
        "a smaller area is better.</p>",
        figs("spider", 620),
        "<h2 id='bars'>Bar charts (mean ± SE)</h2>",
        figs("bars", 420),
        "<h2 id='trials'>Trials</h2>",
        figs("trials", 900),
        "<h2 id='files'>Files</h2><ul>",
        "".join(f"<li><a href='{html.escape(f)}'>{html.escape(f)}</a></li>" for f in files),
        "</ul></body></html>",
    ]
    path = out / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def analyze(
    directory: str | Path,
    out: str | Path | None = None,
    include_restarts: bool = False,
    trial_plots: TrialPlots = "per-condition",
    recompute_metrics: bool = False,
    progress: Callable[[str], None] | None = print,
) -> Path:
    """Analyse the study in ``directory``; returns the path of ``report.html``."""
    say = progress or (lambda _msg: None)
    d = Path(directory)
    o = Path(out) if out is not None else d
    fig_dir = o / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)

    say(f"reading {d / 'trials.csv'}")
    data = load_trials(d, include_restarts=include_restarts)
    notes = list(data.notes)
    logs = find_logs(data, d)
    if recompute_metrics:
        say(f"recomputing metrics from {len(logs)} trial logs")
        _recompute(data, logs, say)
    bal = stats.balance(data)
    if bal.missing:
        for p, conds in sorted(bal.missing.items()):
            notes.append(f"unbalanced: participant {p} lacks {', '.join(conds)}")
        notes.append(
            f"repeated-measures ANOVA on the {len(bal.complete)} complete participant(s); "
            "a linear mixed model on every cell is the alternative (mixed.csv)"
        )

    say("summary tables")
    long = stats.summarize(data)
    long.to_csv(o / "summary_long.csv", index=False)
    stats.summary_wide(data, long).to_csv(o / "summary.csv", index=False)
    (o / "summary.md").write_text(
        f"# {data.study.name or d.name}: mean ± SE per condition\n\n"
        + stats.summary_markdown(data, long)
    )

    say("repeated-measures ANOVA, pairwise comparisons, mixed models")
    anova_parts, pair_parts, mixed_parts = [], [], []
    for m in stats.anova_measures(data):
        a, anova_notes = stats.rm_anova(data, m)
        notes += anova_notes
        anova_parts.append(a)
        pair_parts.append(stats.pairwise(data, m))
        if not stats.balance(data, m.key).balanced:
            mx, n2 = stats.mixed_model(data, m)
            notes += n2
            mixed_parts.append(mx)
    anova_cols = ["metric", "effect", "F", "df1", "df2", "p", "p_corrected", "effect_size"]
    anova = pd.concat([a for a in anova_parts if not a.empty] or [pd.DataFrame(columns=anova_cols)])
    anova.to_csv(o / "anova.csv", index=False)
    pairwise = pd.concat(
        [p for p in pair_parts if not p.empty] or [pd.DataFrame(columns=["metric", "p_corrected"])]
    )
    pairwise.to_csv(o / "pairwise.csv", index=False)
    mixed = pd.concat([p for p in mixed_parts if not p.empty] or [pd.DataFrame()])
    files = ["summary.csv", "summary_long.csv", "summary.md", "anova.csv", "pairwise.csv"]
    if not mixed.empty:
        mixed.to_csv(o / "mixed.csv", index=False)
        files.append("mixed.csv")
        notes.append(
            f"unbalanced data: linear mixed model fitted for {mixed['metric'].nunique()} "
            "measure(s), see mixed.csv"
        )

    say("figures")
    figures: dict[str, list[tuple[str, str]]] = {"spider": _spiders(data, long, fig_dir)}
    plots.bar_grid(data.measures, data.conditions, long, fig_dir / "bars.png")
    figures["bars"] = [("figures/bars.png", "Mean ± SE per condition of every measure")]

    figures["trials"] = []
    chosen: list[int] = []
    if trial_plots == "all":
        chosen = sorted(logs)
    elif trial_plots == "per-condition":
        seen: set[str] = set()
        for i in sorted(logs):
            c = str(data.df.loc[i, "condition"])
            if c not in seen:
                seen.add(c)
                chosen.append(i)
    for n, i in enumerate(chosen, 1):
        r = data.df.loc[i]
        title = f"{r['participant']} · {r['condition']}"
        if "trial_index" in data.df.columns:
            title += f" · trial {r['trial_index']}"
        name = f"trial_{_safe(str(r['participant']))}_{_safe(str(r['condition']))}_{i}.png"
        plots.trial_plot(logs[i], fig_dir / name, title)
        figures["trials"].append((f"figures/{name}", f"{title} ({logs[i].name})"))
        say(f"  trial plot {n}/{len(chosen)}")
    if not logs:
        notes.append("no trial logs found: no per-trial plots")

    (o / "notes.txt").write_text("\n".join(notes) + ("\n" if notes else ""))
    files.append("notes.txt")
    meta: dict[str, object] = {
        "study": data.study.name,
        "participants": len(data.participants),
        "trials": len(data.df),
        "conditions": data.conditions,
        "factors": data.levels,
        "excluded_restarts": 0 if include_restarts else data.excluded_restarts,
        "balanced": bal.balanced,
    }
    (o / "analysis.json").write_text(json.dumps(meta, indent=2, allow_nan=False) + "\n")
    files.append("analysis.json")
    title = f"MASC study analysis: {data.study.name or d.name}"
    path = _write_html(o, title, data, long, anova, pairwise, mixed, notes, figures, files)
    say(f"report: {path}")
    return path
