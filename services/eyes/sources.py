"""Eye-tracker sources: every device gives the one `GazeSampleData` type (published as
`GazeSample` on `eyes/gaze` by the service's core).

Sources (each reached by explicit address, never by network discovery):

* `LslSource`: Lab Streaming Layer inlet through mne-lsl (bundled liblsl). The stream is
  resolved by explicit name and/or source id with liblsl configured for machine scope, IPv4,
  no multicast groups and explicit known peers (`configure_lsl`).
* `TobiiProSource`: Tobii Pro SDK (`tobii_research`), tracker by its address
  (e.g. ``tet-tcp://192.168.71.50``), gaze on the calibrated display area.
* `PupilLabsSource`: Pupil Labs realtime API, device by IP and port.
* `CsvReplaySource`, `McapReplaySource`: file replay (paced by the caller's clock, or all at once;
  the file formats are `world.gaze`'s).
* `SimulatedEyesSource`: an eye model (the simulated participant's) sampled on the caller's clock.

Device libraries are imported lazily, so this module imports without them; a missing library
raises `DeviceLibraryMissing` with the package to install.
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from schemas.workload import GazeSampleData
from world.gaze import make_sample, read_gaze_csv, read_gaze_mcap
from world.screen import ScreenLayout, load_layout


class DeviceLibraryMissing(ImportError):
    pass


class SourceLost(ConnectionError):
    """The device connection is gone (raised by `GazeSource.read`)."""


class GazeSource(ABC):
    """One eye-tracker connection. `open` connects (raises on failure); `read(now_s)` returns
    the samples received since the last call without blocking (raises `SourceLost`)."""

    device: str = "tracker"

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def read(self, now_s: float) -> list[GazeSampleData]: ...

    def close(self) -> None:  # noqa: B027 - optional for sources without resources
        pass


# ---- file replay ------------------------------------------------------------------------------
class _ReplayBase(GazeSource):
    """Replays recorded samples paced by the caller's clock: sample i is released when
    now - t_open >= t_i - t_0 (`paced=False` releases everything at the first read)."""

    def __init__(self, paced: bool = True) -> None:
        self.paced = paced
        self._rows: list[GazeSampleData] = []
        self._i = 0
        self._t_open: float | None = None

    @abstractmethod
    def all_samples(self) -> Iterator[GazeSampleData]: ...

    def open(self) -> None:
        self._rows = list(self.all_samples())
        self._i = 0
        self._t_open = None

    def read(self, now_s: float) -> list[GazeSampleData]:
        if self._i >= len(self._rows):
            return []
        if self._t_open is None:
            self._t_open = now_s
        if not self.paced:
            out, self._i = self._rows[self._i :], len(self._rows)
            return out
        t0 = self._rows[0].t_device_s
        j = self._i
        while j < len(self._rows) and self._rows[j].t_device_s - t0 <= now_s - self._t_open + 1e-9:
            j += 1
        out, self._i = self._rows[self._i : j], j
        return out

    @property
    def finished(self) -> bool:
        return self._i >= len(self._rows) and bool(self._rows)


class CsvReplaySource(_ReplayBase):
    """CSV with header t_device_s,x_px,y_px,aoi,pupil_left_mm,pupil_right_mm,valid (empty cell =
    missing pupil). The AOI column is recomputed from the layout when `recompute_aoi`."""

    def __init__(self, path: str | Path, paced: bool = True, layout: ScreenLayout | None = None,
                 recompute_aoi: bool = False, device: str = "csv-replay") -> None:  # fmt: skip
        super().__init__(paced)
        self.path = Path(path)
        self.layout = layout
        self.recompute = recompute_aoi
        self.device = device

    def all_samples(self) -> Iterator[GazeSampleData]:
        return read_gaze_csv(self.path, self.layout, self.recompute)


class McapReplaySource(_ReplayBase):
    """`eyes/gaze` messages of an MCAP trial log, in file order."""

    def __init__(self, path: str | Path, paced: bool = True, key: str = "eyes/gaze",
                 device: str = "mcap-replay") -> None:  # fmt: skip
        super().__init__(paced)
        self.path = Path(path)
        self.key = key
        self.device = device

    def all_samples(self) -> Iterator[GazeSampleData]:
        return read_gaze_mcap(self.path, self.key)


# ---- simulated participant ---------------------------------------------------------------------
class SimulatedEyesSource(GazeSource):
    """Samples of an `EyeModel` at exactly `rate_hz` on the caller's clock: every read emits the
    samples due since the previous read. `target(t) -> (attention_target, load)` comes from the
    participant's attention model (or a glance schedule)."""

    device = "simulated"

    def __init__(self, model: Any, target: Callable[[float], tuple[str, float]],
                 rate_hz: float = 30.0) -> None:  # fmt: skip
        self.model = model
        self.target = target
        self.rate = rate_hz
        self._k = 0
        self.connected = False
        self.plugged = True
        self._resync = False

    def unplug(self) -> None:
        """Simulate a pulled cable: reads fail and reconnects are refused until `replug`."""
        self.plugged = False

    def replug(self) -> None:
        self.plugged = True

    def open(self) -> None:
        if not self.plugged:
            raise ConnectionError("simulated tracker unplugged")
        # A device that comes back resumes at the current time (nothing buffered meanwhile).
        self._resync = self._k > 0
        self.connected = True

    def read(self, now_s: float) -> list[GazeSampleData]:
        if not (self.connected and self.plugged):
            raise SourceLost("simulated tracker unplugged")
        if self._resync:
            self._k = max(self._k, math.ceil(now_s * self.rate - 1e-9))
            self._resync = False
        out = []
        while self._k / self.rate <= now_s + 1e-9:
            t = self._k / self.rate
            tgt, load = self.target(t)
            out.append(self.model.sample(t, tgt, load))
            self._k += 1
        return out

    def close(self) -> None:
        self.connected = False


# ---- Lab Streaming Layer -----------------------------------------------------------------------
#: liblsl configuration: resolve on this machine only (no multicast groups: the machine scope
#: uses 127.0.0.1 as its only query address), IPv4 only, explicit known peers.
LSL_CONFIG = """[ports]
IPv6 = disable
[multicast]
ResolveScope = machine
AddressesOverride = {{127.0.0.1}}
TTLOverride = 0
[lab]
KnownPeers = {{{peers}}}
"""
_lsl_configured: str | None = None
_lsl_lock = threading.Lock()


def configure_lsl(known_peers: tuple[str, ...] = ("127.0.0.1",)) -> str:
    """Apply LSL_CONFIG once per process, before any other liblsl call (liblsl reads its
    configuration once). Returns the configuration in force."""
    global _lsl_configured
    with _lsl_lock:
        if _lsl_configured is None:
            try:
                from mne_lsl.lsl import set_config_content
            except ImportError as exc:
                raise DeviceLibraryMissing(
                    "LSL needs the package mne-lsl (bundles liblsl)"
                ) from exc
            cfg = LSL_CONFIG.format(peers=", ".join(known_peers))
            set_config_content(cfg)
            _lsl_configured = cfg
        return _lsl_configured


#: Default channel order of an LSL gaze stream (NaN = missing).
LSL_CHANNELS = ("x_px", "y_px", "pupil_left_mm", "pupil_right_mm", "valid")


class LslSource(GazeSource):
    """LSL inlet for a gaze stream with channels LSL_CHANNELS (or `channels`, same names),
    resolved by explicit `name` and/or `source_id` (at least one is required)."""

    def __init__(self, name: str | None = None, source_id: str | None = None,
                 layout: ScreenLayout | None = None, channels: tuple[str, ...] = LSL_CHANNELS,
                 resolve_timeout_s: float = 2.0, device: str = "lsl") -> None:  # fmt: skip
        if not name and not source_id:
            raise ValueError("LslSource needs an explicit stream name or source_id")
        self.name, self.source_id = name, source_id
        self.layout = layout or load_layout()
        self.channels = channels
        self.timeout = resolve_timeout_s
        self.device = device
        self._inlet: Any = None

    def open(self) -> None:
        configure_lsl()
        from mne_lsl.lsl import StreamInlet, resolve_streams

        found = resolve_streams(timeout=self.timeout, name=self.name, source_id=self.source_id)
        if not found:
            raise ConnectionError(f"no LSL stream name={self.name!r} source_id={self.source_id!r}")
        info = found[0]
        if info.n_channels < len(self.channels):
            raise ConnectionError(
                f"LSL stream has {info.n_channels} channels, need {len(self.channels)}"
            )
        # recover=False: a lost stream raises, so the link reports the disconnect itself.
        self._inlet = StreamInlet(info, recover=False)
        self._inlet.open_stream(timeout=self.timeout)
        self._idx = {c: i for i, c in enumerate(self.channels)}

    def read(self, now_s: float) -> list[GazeSampleData]:
        from mne_lsl.lsl._utils import LostError

        if self._inlet is None:
            raise SourceLost("LSL inlet closed")
        try:
            data, ts = self._inlet.pull_chunk(timeout=0.0)
        except LostError as exc:
            raise SourceLost(str(exc)) from None
        out = []
        ix = self._idx
        for row, t in zip(data, ts, strict=False):
            valid = bool(row[ix["valid"]] > 0.5) if "valid" in ix else True
            out.append(make_sample(
                self.layout, float(t), float(row[ix["x_px"]]), float(row[ix["y_px"]]),
                float(row[ix["pupil_left_mm"]]), float(row[ix["pupil_right_mm"]]), valid,
            ))  # fmt: skip
        return out

    def close(self) -> None:
        if self._inlet is not None:
            try:
                self._inlet.close_stream()
            finally:
                self._inlet = None


# ---- Tobii Pro SDK -------------------------------------------------------------------------------
class TobiiProSource(GazeSource):
    """Tobii Pro SDK (`tobii-research`): subscribes to gaze data of the tracker at `address`.

    Gaze points come normalised on the calibrated display area (0..1, origin top-left); they are
    mapped onto the layout rectangle `display_aoi` (the screen the tracker was calibrated on).
    Pupil diameters are in mm. Connection lost/restored notifications become link events.
    """

    def __init__(self, address: str, layout: ScreenLayout | None = None,
                 display_aoi: str = "driving", device: str = "tobii") -> None:  # fmt: skip
        self.address = address
        self.layout = layout or load_layout()
        self.rect = self.layout.rect(display_aoi)
        self.device = device
        self._q: deque[GazeSampleData] = deque(maxlen=4096)
        self._lost = threading.Event()
        self._tracker: Any = None
        self._tr: Any = None

    def open(self) -> None:
        try:
            import tobii_research as tr
        except ImportError as exc:
            raise DeviceLibraryMissing(
                "Tobii Pro trackers need the package tobii-research (wheels for CPython 3.10 only "
                "at the time of writing)"
            ) from exc
        self._tr = tr
        self._tracker = tr.EyeTracker(self.address)
        self._lost.clear()
        self._tracker.subscribe_to(tr.EYETRACKER_GAZE_DATA, self._on_gaze, as_dictionary=True)
        self._tracker.subscribe_to(tr.EYETRACKER_NOTIFICATION_CONNECTION_LOST, self._on_lost)

    def _on_lost(self, *_: Any) -> None:
        self._lost.set()

    def _on_gaze(self, g: dict) -> None:
        # Runs on the SDK's thread: only convert and enqueue.
        r = self.rect
        w, h = r.size
        lv, rv = g.get("left_gaze_point_validity"), g.get("right_gaze_point_validity")
        pts = [
            g[k] for k, v in (("left_gaze_point_on_display_area", lv),
                              ("right_gaze_point_on_display_area", rv)) if v
        ]  # fmt: skip
        pl = g.get("left_pupil_diameter") if g.get("left_pupil_validity") else None
        pr = g.get("right_pupil_diameter") if g.get("right_pupil_validity") else None
        t = float(g["device_time_stamp"]) * 1e-6
        if pts:
            nx = sum(p[0] for p in pts) / len(pts)
            ny = sum(p[1] for p in pts) / len(pts)
            s = make_sample(self.layout, t, r.x_min_px + nx * w, r.y_min_px + ny * h, pl, pr)
        else:
            s = make_sample(self.layout, t, None, None, pl, pr, valid=False)
        self._q.append(s)

    def read(self, now_s: float) -> list[GazeSampleData]:
        if self._lost.is_set():
            raise SourceLost("Tobii: connection lost")
        out = []
        while self._q:
            out.append(self._q.popleft())
        return out

    def close(self) -> None:
        if self._tracker is not None and self._tr is not None:
            try:
                self._tracker.unsubscribe_from_all()
            finally:
                self._tracker = None


# ---- Pupil Labs realtime API ---------------------------------------------------------------------
class PupilLabsSource(GazeSource):
    """Pupil Labs realtime API (Neon / Pupil Invisible) at an explicit `address`:`port`.

    Gaze comes in scene-camera pixels; `to_layout` maps it onto the screen layout (a real station
    needs a marker-based surface mapping; the default is the identity). Pupil diameters (mm) are
    present with Neon's eye-state stream. A reader thread blocks on the device and enqueues.
    """

    def __init__(self, address: str, port: int = 8080, layout: ScreenLayout | None = None,
                 to_layout: Callable[[float, float], tuple[float, float]] | None = None,
                 device: str = "pupil-labs") -> None:  # fmt: skip
        self.address, self.port = address, port
        self.layout = layout or load_layout()
        self.to_layout = to_layout or (lambda x, y: (x, y))
        self.device = device
        self._q: deque[GazeSampleData] = deque(maxlen=4096)
        self._stop = threading.Event()
        self._lost = threading.Event()
        self._dev: Any = None
        self._thread: threading.Thread | None = None

    def open(self) -> None:
        try:
            from pupil_labs.realtime_api.simple import Device
        except ImportError as exc:
            raise DeviceLibraryMissing(
                "Pupil Labs needs the package pupil-labs-realtime-api"
            ) from exc
        self._dev = Device(address=self.address, port=self.port)
        self._stop.clear()
        self._lost.clear()
        self._thread = threading.Thread(target=self._run, name="pupil-labs-gaze", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                g = self._dev.receive_gaze_datum(timeout_seconds=0.5)
                if g is None:
                    continue
                x, y = self.to_layout(float(g.x), float(g.y))
                worn = bool(getattr(g, "worn", True))
                self._q.append(make_sample(
                    self.layout, float(g.timestamp_unix_seconds), x, y,
                    getattr(g, "pupil_diameter_left", None),
                    getattr(g, "pupil_diameter_right", None),
                    valid=worn,
                ))  # fmt: skip
        except Exception:  # any device/network error ends the stream: reported as lost
            self._lost.set()

    def read(self, now_s: float) -> list[GazeSampleData]:
        if self._lost.is_set():
            raise SourceLost("Pupil Labs: stream ended")
        out = []
        while self._q:
            out.append(self._q.popleft())
        return out

    def close(self) -> None:
        self._stop.set()
        if self._dev is not None:
            try:
                self._dev.close()
            finally:
                self._dev = None
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
