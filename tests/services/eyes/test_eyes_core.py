"""The eyes service's core: gaze out, the device's state on `eyes/status` at every link event and
every second, a missing device library reported (not a crash), a slow connect kept off the loop,
and the factory's tracker flags."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

import services.eyes as eyes_service
from masc.runtime.core import Inputs
from schemas import TrialConfig
from schemas.workload import EyeTrackerStatus, GazeSample
from services.eyes.core import EyesCore
from services.eyes.link import TrackerLink
from services.eyes.sources import CsvReplaySource, DeviceLibraryMissing, GazeSource, LslSource
from world.gaze import make_sample, write_gaze_csv
from world.screen import load_layout


class _Steady(GazeSource):
    device = "steady"

    def __init__(self, rate_hz: float = 30.0) -> None:
        self.rate = rate_hz
        self.k = 0
        self.up = True

    def open(self) -> None:
        if not self.up:
            raise ConnectionError("refused")

    def read(self, now_s: float) -> list:
        out = []
        while self.k / self.rate <= now_s + 1e-9:
            out.append(make_sample(load_layout(), self.k / self.rate, 900.0, 500.0, 4.0, 4.0))
            self.k += 1
        return out


def _run(
    core: EyesCore, t0: float, t1: float, dt: float = 1 / 30
) -> list[tuple[float, str, object]]:
    inp = Inputs(core.inputs)
    out = []
    k = 0
    while t0 + k * dt <= t1 + 1e-9:
        t = t0 + k * dt
        out += [(t, key, msg) for key, msg in core.step(t, inp)]
        k += 1
    return out


def test_gaze_and_device_state_every_second():
    core = EyesCore(TrackerLink(_Steady(), retry_s=0.5, silence_s=1.0))
    out = _run(core, 0.0, 3.5)
    gaze = [m for _, k, m in out if k == "eyes/gaze"]
    status = [(t, m) for t, k, m in out if k == "eyes/status"]
    assert len(gaze) == 106 and all(isinstance(m, GazeSample) for m in gaze)
    assert [m.state for _, m in status[:2]] == ["connecting", "connected"]
    periodic = [(t, m) for t, m in status[2:]]
    assert len(periodic) == 3, "one state message a second after the link events"
    for _t, m in periodic:
        assert m.state == "connected" and m.header.valid
        assert m.rate_hz == pytest.approx(30.0, abs=1.5) and m.samples > 0


def test_lost_device_is_stated_until_it_returns():
    src = _Steady()
    core = EyesCore(TrackerLink(src, retry_s=0.5, silence_s=1.0))
    _run(core, 0.0, 1.0)
    src.up = False
    src.rate = 1e-6  # no sample any more: silence
    out = _run(core, 1.0 + 1 / 30, 4.0)
    states = [(t, m) for t, k, m in out if k == "eyes/status"]
    i = next(i for i, (_, m) in enumerate(states) if m.state == "disconnected")
    t_lost, lost = states[i]
    assert 2.0 <= t_lost <= 2.1 and not lost.header.valid, "silence for 1 s: lost"
    assert "no samples" in lost.detail
    states = [m for _, m in states[i + 1 :]]
    assert len(states) == 1
    assert all(m.state == "disconnected" and m.rate_hz == 0.0 for m in states[1:])
    assert all(m.detail == "refused" for m in states[1:]), "why the reconnect fails"


def test_missing_library_is_reported_not_raised(monkeypatch):
    class _NoSdk(GazeSource):
        device = "nosdk"

        def open(self) -> None:
            raise DeviceLibraryMissing("this tracker needs the package some-sdk")

        def read(self, now_s: float) -> list:
            return []

    core = EyesCore(TrackerLink(_NoSdk()))
    out = _run(core, 0.0, 2.1)
    st = [m for _, k, m in out if k == "eyes/status"]
    assert [m.state for m in st] == ["connecting", "disconnected", "disconnected", "disconnected"]
    assert all("some-sdk" in m.detail for m in st[1:])


def test_background_connect_keeps_the_loop_free():
    gate = threading.Event()

    class _Slow(_Steady):
        def open(self) -> None:
            gate.wait(5.0)

    link = TrackerLink(_Slow(), background=True)
    t = time.monotonic()
    assert link.poll(0.0) == [] and not link.connected
    assert time.monotonic() - t < 0.5, "the connect does not block the caller"
    assert link.poll(0.1) == []
    gate.set()
    deadline = time.monotonic() + 5.0
    while not link.connected and time.monotonic() < deadline:
        link.poll(0.2)
        time.sleep(0.01)
    assert link.connected and [e.state for e in link.drain_events()] == ["connecting", "connected"]


def test_factory_flags(tmp_path: Path):
    cfg = TrialConfig(driver="human")
    core = eyes_service.build(cfg, ["--lsl-name", "lab-gaze"])
    assert isinstance(core.link.source, LslSource) and core.link.source.name == "lab-gaze"
    assert core.link.background
    p = tmp_path / "g.csv"
    write_gaze_csv(
        p, [make_sample(load_layout(), k / 30, 900.0, 500.0, 4.0, 4.1) for k in range(9)]
    )
    core = eyes_service.build(cfg, ["--tracker", "csv", "--replay", str(p), "--other-flag", "x"])
    assert isinstance(core.link.source, CsvReplaySource)
    with pytest.raises(ValueError, match="--replay"):
        eyes_service.build(cfg, ["--tracker", "mcap"])
    with pytest.raises(ValueError, match="--tobii-address"):
        eyes_service.build(cfg, ["--tracker", "tobii"])


def test_status_schema_bounds():
    with pytest.raises(ValueError):
        EyeTrackerStatus.model_validate(
            {"header": {"t_mono_ns": 0, "t_sim_s": 0.0, "seq": 1, "valid": True, "trial_id": "",
                        "source": "eyes"}, "device": "x", "state": "connected", "rate_hz": -1.0}
        )  # fmt: skip


def test_markers_are_echoed_with_their_arrival_time():
    from schemas import SyncMarker, unstamped

    core = EyesCore(TrackerLink(_Steady()))
    inp = Inputs(core.inputs)
    inp.deliver("sync/marker", SyncMarker(header=unstamped(), label="m1"), 4.2031)
    out = [(k, m) for k, m in core.step(4.22, inp) if k == "eyes/marker"]
    assert len(out) == 1 and out[0][1].label == "m1" and out[0][1].t_seen_s == 4.2031
    inp.clear_queues()
    assert not [k for k, _ in core.step(4.25, inp) if k == "eyes/marker"], "echoed once"
