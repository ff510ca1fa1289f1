"""eyes service: the eye tracker of the participant's station (LSL, Tobii Pro, Pupil Labs, or a
CSV/MCAP replay), its samples on `eyes/gaze` and the device's state on `eyes/status`. It runs on
the eye-tracker host (role `eye`) whenever a person drives; the simulated participant publishes
its own gaze."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from masc.runtime.core import Core
    from schemas import TrialConfig

    from .sources import GazeSource

TRACKERS = ("lsl", "tobii", "pupil-labs", "csv", "mcap")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="eyes", add_help=False)
    p.add_argument("--tracker", choices=TRACKERS, default="lsl", help="the eye tracker")
    p.add_argument("--lsl-name", default="masc-gaze", help="LSL stream name")
    p.add_argument("--lsl-source-id", default=None, help="LSL stream source id")
    p.add_argument("--tobii-address", default=None, help="e.g. tet-tcp://192.168.71.50")
    p.add_argument("--pupil-address", default=None, help="Pupil Labs device IP")
    p.add_argument("--pupil-port", type=int, default=8080)
    p.add_argument("--replay", default=None, help="gaze file (CSV or MCAP) to replay in real time")
    p.add_argument("--retry-s", type=float, default=1.0, help="reconnect period")
    p.add_argument("--silence-s", type=float, default=1.0, help="no sample this long: lost")
    return p


def source_from_args(a: argparse.Namespace) -> GazeSource:
    from . import sources as s

    if a.tracker == "lsl":
        return s.LslSource(name=a.lsl_name or None, source_id=a.lsl_source_id)
    if a.tracker == "tobii":
        if not a.tobii_address:
            raise ValueError("--tracker tobii needs --tobii-address")
        return s.TobiiProSource(a.tobii_address)
    if a.tracker == "pupil-labs":
        if not a.pupil_address:
            raise ValueError("--tracker pupil-labs needs --pupil-address")
        return s.PupilLabsSource(a.pupil_address, a.pupil_port)
    if not a.replay:
        raise ValueError(f"--tracker {a.tracker} needs --replay FILE")
    return s.CsvReplaySource(a.replay) if a.tracker == "csv" else s.McapReplaySource(a.replay)


def build(cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The process table's factory (masc.runtime.service): a link to the tracker of `--tracker`
    (connected on a thread of its own: a device's connect may block for seconds)."""
    from .core import EyesCore
    from .link import TrackerLink

    a, _ = parser().parse_known_args(list(argv))
    link = TrackerLink(source_from_args(a), a.retry_s, a.silence_s, background=True)
    return EyesCore(link)
