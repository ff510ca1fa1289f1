"""Gaze recordings on the station's screen: the sample built from a tracker's raw point (its AOI
from the screen layout), the CSV format of recorded gaze, and reading gaze back from a CSV file or
an MCAP trial log.

Shared by the eye-tracker service (file replay) and the workload service (training on recorded
sessions), so neither imports the other.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from schemas.workload import AOI, GazeSample, GazeSampleData
from world.screen import ScreenLayout, load_layout

CSV_COLUMNS = ("t_device_s", "x_px", "y_px", "aoi", "pupil_left_mm", "pupil_right_mm", "valid")
_VALID_AOIS = ("driving", "surveillance", "elsewhere")


def pupil_mm(v: Any) -> float | None:
    """A tracker's pupil diameter, or None when missing or outside 0..12 mm (no real pupil)."""
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) and 0.0 < f <= 12.0 else None


def make_sample(
    layout: ScreenLayout, t: float, x: float | None, y: float | None,
    pl: float | None, pr: float | None, valid: bool = True,
) -> GazeSampleData:  # fmt: skip
    """Sample with its AOI from the layout; a non-finite gaze point makes it invalid."""
    if not (valid and x is not None and y is not None and math.isfinite(x) and math.isfinite(y)):
        return GazeSampleData(float(t), 0.0, 0.0, "unknown", pupil_mm(pl), pupil_mm(pr), False)
    return GazeSampleData(
        float(t), float(x), float(y), layout.aoi_of(float(x), float(y)),
        pupil_mm(pl), pupil_mm(pr), True,
    )  # fmt: skip


def _f(v: str | None) -> float | None:
    return None if v is None or v.strip() == "" else float(v)


def read_gaze_csv(
    path: str | Path, layout: ScreenLayout | None = None, recompute_aoi: bool = False
) -> Iterator[GazeSampleData]:
    """Samples of a CSV with header CSV_COLUMNS (empty cell = missing pupil). The AOI column is
    recomputed from the layout when `recompute_aoi`."""
    layout = layout or (load_layout() if recompute_aoi else None)
    with Path(path).open(newline="") as fh:
        for row in csv.DictReader(fh):
            pl = row.get("pupil_left_mm") or None
            pr = row.get("pupil_right_mm") or None
            valid = row["valid"].strip().lower() in ("1", "true", "yes")
            t, x, y = float(row["t_device_s"]), float(row["x_px"]), float(row["y_px"])
            if recompute_aoi and layout is not None:
                yield make_sample(layout, t, x, y, _f(pl), _f(pr), valid)
            else:
                raw = row.get("aoi") or "unknown"
                aoi: AOI = raw if valid and raw in _VALID_AOIS else "unknown"  # type: ignore[assignment]
                yield GazeSampleData(t, x, y, aoi, pupil_mm(_f(pl)), pupil_mm(_f(pr)), valid)


def write_gaze_csv(path: str | Path, samples: Iterable[GazeSampleData]) -> None:
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(CSV_COLUMNS)
        for s in samples:
            wr.writerow([
                repr(s.t_device_s), repr(s.x_px), repr(s.y_px), s.aoi,
                "" if s.pupil_left_mm is None else repr(s.pupil_left_mm),
                "" if s.pupil_right_mm is None else repr(s.pupil_right_mm), int(s.valid),
            ])  # fmt: skip


def read_gaze_mcap(path: str | Path, key: str = "eyes/gaze") -> Iterator[GazeSampleData]:
    """The `key` messages of an MCAP trial log (masc.runtime.mcaplog.read_log), in file order."""
    from masc.runtime.mcaplog import read_log

    for k, msg, _log_ns in read_log(Path(path), topics=[key]):
        if k == key and isinstance(msg, GazeSample):
            yield msg.data()


def read_gaze_file(path: str | Path) -> list[GazeSampleData]:
    """Gaze samples from a CSV (columns CSV_COLUMNS) or an MCAP trial log (`eyes/gaze`)."""
    path = Path(path)
    return list(read_gaze_mcap(path) if path.suffix == ".mcap" else read_gaze_csv(path))
