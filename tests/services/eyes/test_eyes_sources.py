"""Eye-tracker sources: file replay (CSV, MCAP), link events, LSL on this machine only."""

from __future__ import annotations

import importlib.util
import math
import time
from pathlib import Path

import pytest

from masc.runtime.stamp import stamp
from schemas.workload import GazeSample, GazeSampleData
from services.eyes.link import TrackerLink
from services.eyes.sources import (
    CsvReplaySource,
    DeviceLibraryMissing,
    GazeSource,
    LslSource,
    McapReplaySource,
    SimulatedEyesSource,
    SourceLost,
    TobiiProSource,
)
from services.participant.eyes import EyeModel, EyeParams, load_eye_population
from world.gaze import make_sample, write_gaze_csv
from world.screen import load_layout


@pytest.fixture(scope="module")
def samples():
    m = EyeModel(EyeParams.draw(load_eye_population(), 1), seed=1)
    return [
        m.sample(k / 30, "surveillance" if 30 <= k < 60 else "driving", 0.4) for k in range(150)
    ]


def test_csv_replay_roundtrip_and_pacing(tmp_path: Path, samples):
    p = tmp_path / "gaze.csv"
    write_gaze_csv(p, samples)
    src = CsvReplaySource(p)
    assert list(src.all_samples()) == samples
    src.open()
    first = src.read(100.0)  # replay starts at the first read
    assert first == samples[:1]
    got = first + src.read(101.0)  # one second later: 30 more samples
    assert got == samples[:31]
    got += src.read(200.0)
    assert got == samples and src.finished


def test_csv_replay_recomputes_aoi(tmp_path: Path):
    layout = load_layout()
    p = tmp_path / "g.csv"
    p.write_text(
        "t_device_s,x_px,y_px,aoi,pupil_left_mm,pupil_right_mm,valid\n"
        "0.0,100,100,unknown,4.0,,1\n0.033,2500,500,driving,4.0,4.1,1\n0.066,nan,nan,,,,0\n"
    )
    rows = list(CsvReplaySource(p, layout=layout, recompute_aoi=True).all_samples())
    assert [r.aoi for r in rows] == ["driving", "surveillance", "unknown"]
    assert rows[0].pupil_right_mm is None and not rows[2].valid


def test_mcap_replay(tmp_path: Path, samples):
    mcaplog = pytest.importorskip("masc.runtime.mcaplog")
    path = tmp_path / "trial.mcap"
    with mcaplog.TrialLogWriter(path, {"trial_id": "t1"}) as w:
        for i, s in enumerate(samples):
            msg = GazeSample.from_data(s, "simulated")
            stamp(msg, seq=i + 1, t_sim_s=s.t_device_s, t_mono_ns=int(s.t_device_s * 1e9),
                  trial_id="t1", source="eyes")  # fmt: skip
            w.write("eyes/gaze", msg, int(s.t_device_s * 1e9))
    assert list(McapReplaySource(path).all_samples()) == samples


class _Flaky(GazeSource):
    device = "flaky"

    def __init__(self):
        self.up = True
        self.t = 0.0

    def open(self):
        if not self.up:
            raise ConnectionError("refused")

    def read(self, now_s):
        if not self.up:
            raise SourceLost("gone")
        return [make_sample(load_layout(), now_s, 900.0, 500.0, 4.0, 4.0)]


def test_link_reports_disconnect_and_reconnect():
    src = _Flaky()
    link = TrackerLink(src, retry_s=0.5, silence_s=1.0)
    assert len(link.poll(0.0)) == 1
    src.up = False
    assert link.poll(0.1) == []
    assert link.poll(0.2) == [] and link.poll(0.7) == []  # retry refused
    src.up = True
    assert link.poll(0.8) == []  # before the next retry time (0.7 + 0.5)
    assert len(link.poll(1.3)) == 1
    ev = [(e.state, e.t_s) for e in link.drain_events()]
    assert ev == [("connecting", 0.0), ("connected", 0.0), ("disconnected", 0.1),
                  ("reconnected", 1.3)]  # fmt: skip
    assert link.reconnects == 1 and link.samples == 2


def test_link_detects_silence():
    m = EyeModel(EyeParams.draw(load_eye_population(), 2), seed=2)
    src = SimulatedEyesSource(m, lambda t: ("driving", 0.2))
    link = TrackerLink(src, retry_s=0.5, silence_s=1.0)
    assert len(link.poll(0.5)) == 16  # samples at 0, 1/30, ..., 0.5
    src.target = lambda t: ("driving", 0.2)
    src.rate = 1e-3  # the device stops sending (next sample in 1000 s)
    link.poll(1.0)
    link.poll(1.6)
    assert [e.state for e in link.drain_events()][-1] == "disconnected"


def test_tobii_without_sdk_is_a_clear_error():
    if importlib.util.find_spec("tobii_research") is not None:
        pytest.skip("tobii-research installed: a real tracker address would be needed")
    link = TrackerLink(TobiiProSource("tet-tcp://127.0.0.1"))
    with pytest.raises(DeviceLibraryMissing, match="tobii-research"):
        link.poll(0.0)


def test_lsl_needs_an_explicit_stream():
    with pytest.raises(ValueError, match="explicit"):
        LslSource()


def _igmp_groups() -> set[str]:
    """IPv4 multicast groups joined on this host (hex, as /proc/net/igmp lists them)."""
    out = set()
    for line in Path("/proc/net/igmp").read_text().splitlines()[1:]:
        parts = line.split()
        if parts and len(parts[0]) == 8 and all(c in "0123456789ABCDEF" for c in parts[0]):
            out.add(parts[0])
    return out


def _hex_le(ip: str) -> str:
    return "".join(f"{int(b):02X}" for b in reversed(ip.split(".")))


LSL_GROUPS = {_hex_le(a) for a in ("224.0.0.183", "239.255.172.215", "224.0.0.1")} - {
    _hex_le("224.0.0.1")  # all-hosts: joined by the kernel on every interface anyway
}


@pytest.mark.skipif(
    importlib.util.find_spec("mne_lsl") is None or not Path("/proc/net/igmp").exists(),
    reason="needs mne-lsl and /proc/net/igmp (to prove no multicast group is joined)",
)
def test_lsl_inlet_on_this_machine_without_multicast():
    """An outlet and the adapter's inlet with the adapter's liblsl configuration (machine scope,
    127.0.0.1 as the only query address): samples flow, and no LSL multicast group is joined."""
    from services.eyes.sources import configure_lsl

    cfg = configure_lsl()
    assert "ResolveScope = machine" in cfg
    import numpy as np
    from mne_lsl.lsl import StreamInfo, StreamOutlet

    before = _igmp_groups()
    assert _hex_le("224.0.0.1") in before  # the parser reads the kernel's table
    sid = f"masc-test-{time.monotonic_ns()}"
    info = StreamInfo("masc-test-gaze", "Gaze", 5, 30.0, "float64", sid)
    outlet = StreamOutlet(info)
    try:
        src = LslSource(source_id=sid, resolve_timeout_s=3.0)
        link = TrackerLink(src, retry_s=0.2, silence_s=5.0)
        got = []
        deadline = time.monotonic() + 10.0
        while not link.connected and time.monotonic() < deadline:
            link.poll(time.monotonic())
        assert link.connected, "LSL stream not resolved on 127.0.0.1"
        sent = np.array([[900.0, 500.0, 4.1, 4.2, 1.0], [2500.0, 500.0, math.nan, 4.3, 1.0],
                         [0.0, 0.0, math.nan, math.nan, 0.0]])  # fmt: skip
        while len(got) < 3 and time.monotonic() < deadline:
            outlet.push_chunk(sent if not got else sent[:0])
            time.sleep(0.05)
            got += link.poll(time.monotonic())
        assert [g.aoi for g in got[:3]] == ["driving", "surveillance", "unknown"]
        assert got[0].pupil_left_mm == pytest.approx(4.1) and got[1].pupil_left_mm is None
        joined = _igmp_groups() - before
        assert not (joined & LSL_GROUPS), f"LSL joined multicast groups {joined}"
        src.close()
    finally:
        del outlet


def test_sample_data_message_roundtrip(samples):
    for s in samples[:20]:
        m = GazeSample.from_data(s, "simulated")
        assert m.data() == s
        assert isinstance(m.x_px, float)
    bad = GazeSampleData(0.0, 1.0, 2.0, "driving", 4.0, 4.0, True)
    assert GazeSample.from_data(bad, "x").pupil_left_mm == 4.0
