"""Figures of the analysis (matplotlib, Agg canvas, PNG): spider plots, bar charts, trial plots.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot, no global backend state), so the
module works headless and in threads.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import cast

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes

import schemas
from masc.lab.metrics import METRIC_TOPICS, metrics_and_trace, pair_nearest
from masc.runtime import mcaplog

from .data import Measure

DPI = 110
#: Spider axes: the best group sits on this ring, the worst on 1 (so no polygon collapses).
SPIDER_INNER = 0.1
#: Ring of an axis on which every group has the same value.
SPIDER_TIE = 0.55


def spider_normalise(
    means: dict[str, dict[str, float]], measures: Sequence[Measure]
) -> dict[str, dict[str, float]]:
    """Per axis, map group means onto [SPIDER_INNER, 1] with the best group inside.

    Lower-is-better measures: r = inner + (1 - inner) (v - min) / (max - min); higher-is-better
    ones are mirrored (v -> max - v), so on every axis a smaller radius is better and a smaller
    polygon area is a better scheme (the dissertation's reading of its spider plots).
    """
    out: dict[str, dict[str, float]] = {}
    for m in measures:
        vals = means[m.key]
        lo, hi = min(vals.values()), max(vals.values())
        span = hi - lo
        r = {}
        for g, v in vals.items():
            if span <= 1e-12 * max(1.0, abs(hi)):
                r[g] = SPIDER_TIE
            else:
                x = (v - lo) / span if m.better == "lower" else (hi - v) / span
                r[g] = SPIDER_INNER + (1.0 - SPIDER_INNER) * x
        out[m.key] = r
    return out


def polygon_area(radii: Sequence[float]) -> float:
    """Area of a spider polygon with equally spaced axes."""
    r = np.asarray(radii, float)
    n = r.size
    return float(0.5 * math.sin(2 * math.pi / n) * np.sum(r * np.roll(r, -1)))


def spider_plot(
    means: dict[str, dict[str, float]],
    measures: Sequence[Measure],
    groups: Sequence[str],
    path: str | os.PathLike[str],
    title: str,
) -> dict[str, float]:
    """Draw one spider plot (one polygon per group); returns each group's polygon area."""
    radii = spider_normalise(means, measures)
    n = len(measures)
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    fig = Figure(figsize=(8.5, 8.0), dpi=DPI, layout="constrained")
    ax = cast(PolarAxes, fig.add_subplot(projection="polar"))
    areas = {}
    for g in groups:
        r = [radii[m.key][g] for m in measures]
        areas[g] = polygon_area(r)
        ax.plot(np.append(ang, ang[0]), r + r[:1], lw=1.6, label=f"{g} (area {areas[g]:.2f})")
        ax.fill(np.append(ang, ang[0]), r + r[:1], alpha=0.08)
    ax.set_xticks(ang)
    ax.set_xticklabels([m.label for m in measures], fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_yticks([SPIDER_INNER, 0.5, 1.0])
    ax.set_yticklabels(["best", "", "worst"], fontsize=7)
    ax.set_rlabel_position(90 / n)
    ax.set_title(title, fontsize=10)
    fig.legend(loc="outside lower center", ncol=min(3, len(groups)), fontsize=8)
    fig.savefig(path)
    return areas


def bar_grid(
    measures: Sequence[Measure],
    conditions: Sequence[str],
    long: pd.DataFrame,
    path: str | os.PathLike[str],
) -> None:
    """Bar charts of every measure in one figure: mean +- standard error per condition."""
    n = len(measures)
    cols = min(4, max(1, n))
    rows = max(1, math.ceil(n / cols))
    w = max(3.2, 0.45 * len(conditions) + 1.4)
    fig = Figure(figsize=(cols * w, rows * 3.1), dpi=DPI)
    # fixed margins: a layout engine over a dozen axes costs seconds and gains little here
    fig.subplots_adjust(left=0.06, right=0.98, top=0.95, bottom=0.1, hspace=0.75, wspace=0.3)
    axs = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    x = np.arange(len(conditions))
    for ax, m in zip(axs, measures, strict=False):
        sub = long.loc[long["measure"] == m.key].set_index("condition").loc[list(conditions)]
        mean = np.nan_to_num(sub["mean"].to_numpy(float), nan=0.0)
        err = np.nan_to_num(sub["se"].to_numpy(float), nan=0.0)
        ax.bar(x, mean, yerr=err, capsize=2, color="#4c78a8")
        ax.set_xticks(x)
        ax.set_xticklabels(conditions, rotation=40, ha="right", fontsize=6)
        ax.tick_params(axis="y", labelsize=7)
        ax.set_title(f"{m.label} ({m.unit})" if m.unit else m.label, fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    for ax in axs[n:]:
        ax.set_visible(False)
    fig.savefig(path)


def _track_xy(
    md: dict[str, str],
) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]] | None:
    """Centre line and obstacle positions of the trial's track, if the track can be rebuilt."""
    try:
        from world.track import load_track

        cfg = json.loads(md["config"])
        track = load_track(str(cfg["track"]), obstacles=False)
        obstacles = [float(s) for s in json.loads(md.get("obstacles_s", "[]"))]
        track = track.with_obstacles(tuple(obstacles))
        return np.asarray(track.x), np.asarray(track.y), track.obstacle_xy()
    except Exception:  # a plot without the centre line beats no plot
        return None


def trial_plot(log_path: str | os.PathLike[str], path: str | os.PathLike[str], title: str) -> dict:
    """Per-trial figure from a trial log: path on the track, lateral error, torques, beta, w and
    speed over distance; the obstacle-avoidance stage shaded. Returns the trial's metrics."""
    md = mcaplog.read_metadata(log_path)
    obstacles = [float(s) for s in json.loads(md.get("obstacles_s", "[]"))]
    length = json.loads(md["track_length_m"]) if "track_length_m" in md else None
    wanted = (*METRIC_TOPICS, "workload/estimate", "autonomy/speed_limit")
    msgs = list(mcaplog.read_log(log_path, topics=wanted))
    metrics, tr = metrics_and_trace(msgs, obstacles, length)
    states = sorted(
        (m for _k, m, _ in msgs if isinstance(m, schemas.VehicleState)),
        key=lambda m: m.header.t_sim_s,
    )
    t_state = np.array([m.header.t_sim_s for m in states])
    s_state = np.array([m.s_m for m in states])

    def series(key: str, *fields: str) -> tuple[np.ndarray, list[np.ndarray]]:
        ms = [m for k, m, _ in msgs if k == key]
        t = np.array([m.header.t_sim_s for m in ms])
        idx = pair_nearest(t, t_state, 0.25)
        ok = idx >= 0
        vals = [
            np.array([np.nan if getattr(m, f) is None else getattr(m, f) for m in ms], float)[ok]
            for f in fields
        ]
        return s_state[idx[ok]] if ok.any() else np.array([]), vals

    fig = Figure(figsize=(11, 10), dpi=DPI)
    axs = fig.subplots(3, 2)
    ax = axs[0, 0]
    geo = _track_xy(md)
    if geo is not None:
        ax.plot(geo[0], geo[1], color="0.6", lw=1, ls="--", label="centre line")
        for i, (ox, oy) in enumerate(geo[2]):
            ax.plot(ox, oy, "o", color="red", ms=5, label="obstacle" if i == 0 else None)
    ax.plot([m.x_m for m in states], [m.y_m for m in states], lw=1.2, label="vehicle")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("path on the track", fontsize=9)
    ax.legend(fontsize=7)

    def shade(a) -> None:
        for lo, hi, near in tr.excursions:
            if near:
                a.axvspan(tr.s_m[lo], tr.s_m[hi], color="orange", alpha=0.2, lw=0)
        for s in obstacles:
            a.axvline(s, color="red", lw=0.8, alpha=0.6)
        a.grid(alpha=0.3)
        a.set_xlabel("distance along the track s (m)")

    ax = axs[0, 1]
    ax.plot(tr.s_m, tr.lateral_error_m, lw=1)
    for y in (-1.0, 1.0):
        ax.axhline(y, color="0.5", lw=0.6, ls=":")
    ax.set_ylabel("lateral error (m)")
    ax.set_title("lateral error (avoidance stage shaded)", fontsize=9)
    shade(ax)

    ax = axs[1, 0]
    ax.plot(tr.s_m, tr.tau_h_nm, lw=0.8, label="tau_h (wheel sensor)")
    s_arb, (tau_a, tau_ff, beta, w_arb) = series(
        "arbiter/output", "tau_a_nm", "tau_ff_nm", "beta", "w"
    )
    if s_arb.size:
        ax.plot(s_arb, tau_a, lw=0.8, label="tau_a")
        ax.plot(s_arb, tau_ff, lw=0.8, label="tau_ff = beta tau_a")
    ax.set_ylabel("torque (Nm)")
    ax.set_title("torques", fontsize=9)
    ax.legend(fontsize=7)
    shade(ax)

    ax = axs[1, 1]
    if s_arb.size:
        ax.plot(s_arb, beta, lw=1)
    else:
        ax.text(0.5, 0.5, "no arbiter/output in log", ha="center", transform=ax.transAxes)
    ax.set_ylabel("beta")
    ax.set_title("assistance level beta", fontsize=9)
    shade(ax)

    ax = axs[2, 0]
    s_w, (w, e) = series("workload/estimate", "w", "e")
    if s_w.size:
        ax.plot(s_w, w, lw=1, label="w (workload/estimate)")
        ax2 = ax.twinx()
        ax2.plot(s_w, e, lw=0.8, color="tab:green", label="e")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("eyes on road e")
    elif s_arb.size and np.isfinite(w_arb).any():
        ax.plot(s_arb, w_arb, lw=1, label="w (as the arbiter used it)")
    else:
        ax.text(0.5, 0.5, "no workload in log", ha="center", transform=ax.transAxes)
    ax.set_ylim(-5, 105)
    ax.set_ylabel("workload w")
    ax.set_title("workload", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    shade(ax)

    ax = axs[2, 1]
    ax.plot(s_state, [m.u_mps for m in states], lw=1, label="speed u")
    s_lim, (vmax,) = series("autonomy/speed_limit", "speed_max_mps")
    if s_lim.size:
        ax.plot(s_lim, vmax, lw=0.8, ls="--", label="speed limit")
    ax.set_ylabel("speed (m/s)")
    ax.set_title("speed", fontsize=9)
    ax.legend(fontsize=7)
    shade(ax)

    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    return metrics
