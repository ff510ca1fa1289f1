"""Reading a study's trial table (``trials.csv``) and its design (``study.json``).

Columns of ``trials.csv`` (docs/analysis.md): ``participant``, ``trial_index``, ``condition``, one
column per factor, every key of ``metrics.json``, ``detection_accuracy_pct``, ``restarts``,
``tlx_raw``, ``workload_scale``, ``trust_scale``; optionally ``attempt`` / ``restarted`` (restart
bookkeeping) and ``log`` (path of the trial's MCAP log, relative to DIR).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from masc.lab.metrics import METRIC_KEYS, TEXT_KEYS


@dataclass(frozen=True)
class Measure:
    """One row of the summary table: what it is and which direction is better."""

    key: str
    label: str
    unit: str
    better: Literal["lower", "higher"]
    kind: Literal["metric", "survey", "bookkeeping"] = "metric"
    binary: bool = False  # proportions (completed, rollover): summarised, not in ANOVA or spider


_M = Measure
#: Known measures in table order (spec section 6). Unknown numeric columns are added after them
#: as metrics where lower is better.
MEASURES: dict[str, Measure] = {
    m.key: m
    for m in [
        _M("lane_keeping_error_m", "Lane-keeping error", "m", "lower"),
        _M("lane_keeping_torque_nm", "Lane-keeping torque", "Nm", "lower"),
        _M("emergency_deviation_m", "Deviation under emergency", "m", "lower"),
        _M("obstacle_avoidance_torque_nm", "Obstacle-avoidance torque", "Nm", "lower"),
        _M("mission_duration_s", "Mission duration", "s", "lower"),
        _M("obstacles_hit", "Obstacles hit", "", "lower"),
        _M("liftoff_s", "Tyre lift-off time", "s", "lower"),
        _M("detection_accuracy_pct", "Detection accuracy", "%", "higher"),
        _M("tlx_raw", "NASA-TLX (raw)", "", "lower", "survey"),
        _M("workload_scale", "Workload (scale)", "", "lower", "survey"),
        _M("trust_scale", "Trust (scale)", "", "higher", "survey"),
        _M("restarts", "Restarts", "", "lower", "bookkeeping"),
        _M("completed", "Completed", "fraction", "higher", binary=True),
        _M("rollover", "Rollover", "fraction", "lower", binary=True),
    ]
}
assert set(METRIC_KEYS) - set(TEXT_KEYS) <= set(MEASURES), "every metrics.json key needs a Measure"

#: Columns that are neither factors nor measures.
BOOKKEEPING = frozenset(
    {
        "participant",
        "trial_index",
        "condition",
        "attempt",
        "restarted",
        "log",
        "trial_id",
        "seed",
        "participant_seed",
        "track",
        "order",
        "position",
        "block",
        "session",
    }
)
_TRUE = frozenset({"true", "1", "yes", "y", "t"})


@dataclass
class Study:
    """Within-subject design: factor -> levels (in the order tables and plots use)."""

    name: str = ""
    factors: dict[str, list[str]] = field(default_factory=dict)
    scheme_factors: list[str] = field(default_factory=list)


def load_study(path: str | Path) -> Study:
    """Read ``study.json``: ``{"name": ..., "factors": {name: [levels]} | [{"name", "levels"}],
    "scheme_factors": [...]}``; other keys are ignored."""
    raw = json.loads(Path(path).read_text())
    fac = raw.get("factors", {})
    if isinstance(fac, list):
        fac = {f["name"]: f["levels"] for f in fac}
    if not isinstance(fac, dict):
        raise ValueError(f"{path}: 'factors' must be a mapping or a list of {{name, levels}}")
    factors = {str(k): [str(v) for v in levels] for k, levels in fac.items()}
    return Study(
        name=str(raw.get("name", raw.get("study", ""))),
        factors=factors,
        scheme_factors=[str(f) for f in raw.get("scheme_factors", [])],
    )


@dataclass
class TrialData:
    """The trial table after restart filtering, with its design."""

    df: pd.DataFrame  # one row per kept trial
    factors: list[str]
    levels: dict[str, list[str]]
    conditions: list[str]  # in design order
    measures: list[Measure]  # measures present with at least one value
    study: Study
    n_rows_read: int = 0
    excluded_restarts: int = 0
    include_restarts: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def participants(self) -> list[str]:
        return sorted(self.df["participant"].unique().tolist())

    def condition_levels(self, condition: str) -> dict[str, str]:
        row = self.df.loc[self.df["condition"] == condition].iloc[0]
        return {f: str(row[f]) for f in self.factors}


def _truthy(v: object) -> bool:
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return False
    return str(v).strip().lower() in _TRUE


def _as_number(col: pd.Series) -> pd.Series | None:
    """Column as floats (booleans -> 0/1), or None if it is not numeric."""
    if col.dtype == bool:
        return col.astype(float)
    if pd.api.types.is_numeric_dtype(col):
        return col.astype(float)
    low = col.dropna().astype(str).str.strip().str.lower()
    if len(low) and low.isin(["true", "false"]).all():
        return col.map(lambda v: np.nan if pd.isna(v) else float(_truthy(v)))
    conv = pd.to_numeric(col, errors="coerce")
    if conv.notna().sum() == col.notna().sum():
        return conv.astype(float)
    return None


def _infer_factors(df: pd.DataFrame) -> list[str]:
    """Columns (other than known measures and bookkeeping) that take exactly one value per
    condition and at least two values overall."""
    out = []
    for c in df.columns:
        if c in BOOKKEEPING or c in MEASURES:
            continue
        per_cond = df.groupby("condition")[c].nunique(dropna=False)
        if (per_cond == 1).all() and df[c].nunique() >= 2:
            out.append(c)
    return out


def load_trials(
    directory: str | Path,
    include_restarts: bool = False,
    study: Study | None = None,
) -> TrialData:
    """Read ``DIR/trials.csv`` (and ``DIR/study.json`` if present); drop restarted attempts.

    Restarted attempts: rows whose ``restarted`` column is true; without that column but with
    ``attempt``, every row but the last attempt of its (participant, condition).
    """
    d = Path(directory)
    df = pd.read_csv(d / "trials.csv", dtype={"participant": str, "condition": str})
    for col in ("participant", "condition"):
        if col not in df.columns:
            raise ValueError(f"{d / 'trials.csv'}: missing column {col!r}")
    n_read = len(df)
    notes: list[str] = []
    if study is None and (d / "study.json").exists():
        study = load_study(d / "study.json")
    study = study or Study()

    excluded = 0
    if "restarted" in df.columns:
        mask = df["restarted"].map(_truthy)
        excluded = int(mask.sum())
        if not include_restarts:
            df = df.loc[~mask]
    elif "attempt" in df.columns:
        last = df.groupby(["participant", "condition"])["attempt"].transform("max")
        mask = df["attempt"] < last
        excluded = int(mask.sum())
        if not include_restarts:
            df = df.loc[~mask]
    if include_restarts and excluded:
        notes.append(f"{excluded} restarted attempt(s) included (--include-restarts)")
    elif excluded:
        notes.append(f"{excluded} restarted attempt(s) excluded")
    df = df.reset_index(drop=True)

    if study.factors:
        factors = [f for f in study.factors if f in df.columns]
        missing = [f for f in study.factors if f not in df.columns]
        if missing:
            notes.append(f"factors of study.json not in trials.csv: {', '.join(missing)}")
    else:
        factors = _infer_factors(df)
    for f in factors:
        df[f] = df[f].map(lambda v: str(v) if not pd.isna(v) else v)
        if (df.groupby("condition")[f].nunique() > 1).any():
            raise ValueError(f"factor {f!r} takes several levels within one condition")

    # numeric measures: the known ones, then any other numeric column
    measure_cols: set[str] = set()
    for c in df.columns:
        if c in BOOKKEEPING or c in factors:
            continue
        num = _as_number(df[c])
        if num is not None:
            df[c] = num
            measure_cols.add(c)

    levels: dict[str, list[str]] = {}
    for f in factors:
        seen = [str(v) for v in pd.unique(df[f].dropna())]
        order = [lv for lv in study.factors.get(f, []) if lv in seen]
        levels[f] = order + sorted(lv for lv in seen if lv not in order)

    conds = [str(c) for c in pd.unique(df["condition"])]
    if factors:
        rank = {tuple(combo): i for i, combo in enumerate(itertools.product(*levels.values()))}
        first = df.groupby("condition")[factors].first()
        conds.sort(key=lambda c: rank.get(tuple(first.loc[c, f] for f in factors), len(rank)))

    known = [m for k, m in MEASURES.items() if k in measure_cols]
    extra = [
        Measure(c, c, "", "lower") for c in df.columns if c in measure_cols and c not in MEASURES
    ]
    measures = [m for m in known + extra if df[m.key].notna().any()]
    return TrialData(
        df=df,
        factors=factors,
        levels=levels,
        conditions=conds,
        measures=measures,
        study=study,
        n_rows_read=n_read,
        excluded_restarts=excluded,
        include_restarts=include_restarts,
        notes=notes,
    )
