"""surveillance service."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from masc.runtime.core import Core
    from schemas import TrialConfig


def build(cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The process table's factory (masc.runtime.service)."""
    from .core import SurveillanceCore

    # the task alone (its training phase) follows its schedule in time, not along the track
    return SurveillanceCore(cfg, schedule_by="time" if cfg.task_only else "distance")
