"""The driver view of a recorded trial, at real speed, with pause and seek:

    python -m services.display --replay DIR/trial.mcap [--speed 1.0] [--paused] [--start-s T]
                               [--refresh-hz HZ] [--theme road|offroad] [--host H] [--port P]

The log's vehicle states go through the same core as in a live trial (frames at the trial's
refresh rate, on the refresh grid of the recording), so the replay shows what the participant
saw. Crashed (unfinished) logs are read as far as they go (masc.runtime.mcaplog.read_log).
Keys on the page: Space pauses and plays, Left/Right seek 5 s (docs/display.md).
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from masc.runtime.mcaplog import read_log, read_metadata
from schemas import TrialConfig, VehicleEvent, VehicleState
from world.track import load_track

from . import params as display_params
from . import url
from .core import DisplayCore
from .server import Engine, bind, create_app, make_server

#: how often pages get the replay position (s)
POSITION_PERIOD_S = 0.25


class Playback:
    """Where a replay is in trial time: playing at `speed` from an anchor, or paused (pure:
    the caller gives the monotonic time)."""

    def __init__(self, t_start_s: float, t_end_s: float, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError("speed must be positive")
        self.t_start_s, self.t_end_s, self.speed = t_start_s, t_end_s, speed
        self.playing = False
        self._t = t_start_s  # position when paused, or at the anchor when playing
        self._anchor_s = 0.0

    def position(self, now_s: float) -> float:
        if not self.playing:
            return self._t
        return min(self.t_end_s, self._t + (now_s - self._anchor_s) * self.speed)

    def play(self, now_s: float) -> None:
        if not self.playing:
            if self._t >= self.t_end_s:
                self._t = self.t_start_s  # at the end: play again from the start
            self._anchor_s = now_s
            self.playing = True

    def pause(self, now_s: float) -> None:
        if self.playing:
            self._t = self.position(now_s)
            self.playing = False

    def seek(self, t_s: float, now_s: float) -> float:
        self._t = min(max(t_s, self.t_start_s), self.t_end_s)
        self._anchor_s = now_s
        return self._t


def load_trial(
    path: Path,
) -> tuple[TrialConfig, list[VehicleState], list[VehicleEvent]]:
    """The trial's configuration and its vehicle states (in time order) and events."""
    md = read_metadata(path)
    if "config" not in md:
        raise ValueError(f"{path}: no trial metadata (not a MASC trial log?)")
    cfg = TrialConfig.model_validate_json(md["config"])
    states: list[VehicleState] = []
    events: list[VehicleEvent] = []
    for _, msg, _ in read_log(path, ("vehicle/state", "vehicle/event")):
        if isinstance(msg, VehicleState):
            states.append(msg)
        elif isinstance(msg, VehicleEvent):
            events.append(msg)
    if not states:
        raise ValueError(f"{path}: no vehicle states to replay")
    states.sort(key=lambda m: m.header.t_sim_s)
    events.sort(key=lambda m: m.header.t_sim_s)
    return cfg, states, events


class Replay:
    """Emits the log's states to the core as the playback clock passes them."""

    def __init__(
        self,
        engine: Engine,
        states: list[VehicleState],
        speed: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.engine = engine
        self.states = states
        self.times = [s.header.t_sim_s for s in states]
        self.clock = clock
        self.playback = Playback(self.times[0], self.times[-1], speed)
        self.next_i = 0
        self._wake = threading.Event()
        self._lock = threading.Lock()

    def state(self) -> dict[str, Any]:
        pb = self.playback
        return {
            "type": "replay",
            "playing": pb.playing,
            "t_s": round(pb.position(self.clock()), 4),
            "t_start_s": pb.t_start_s,
            "t_end_s": pb.t_end_s,
            "speed": pb.speed,
        }

    def command(self, command: str, t_s: float | None) -> dict[str, Any]:
        now = self.clock()
        with self._lock:
            if command == "play":
                if self.playback.position(now) >= self.playback.t_end_s:
                    self._show(self.playback.t_start_s, now)
                self.playback.play(now)
            elif command == "pause":
                self.playback.pause(now)
            elif command == "seek" and t_s is not None:
                self._show(self.playback.seek(t_s, now), now)
            st = self.state()
        self.engine.hub.broadcast(st)
        self._wake.set()
        return st

    def _show(self, t_s: float, now_s: float) -> None:
        """Show the state at t_s at once; play on from the one after it."""
        i = min(bisect.bisect_left(self.times, t_s - 1e-9), len(self.states) - 1)
        with self.engine.lock:
            frame = self.engine.core.show_now(self.states[i], round(now_s * 1e9))
        self.engine.hub.broadcast(frame)
        self.next_i = i + 1

    def run(self, stop: threading.Event) -> None:
        next_position = 0.0
        while not stop.is_set():
            now = self.clock()
            with self._lock:
                pos = self.playback.position(now)
                due = []
                while self.next_i < len(self.states) and self.times[self.next_i] <= pos + 1e-9:
                    due.append(self.states[self.next_i])
                    self.next_i += 1
                if self.playback.playing and self.next_i >= len(self.states):
                    self.playback.pause(now)
                wait = POSITION_PERIOD_S
                if self.playback.playing and self.next_i < len(self.states):
                    wait = (self.times[self.next_i] - pos) / self.playback.speed
            for st in due:
                with self.engine.lock:
                    frame = self.engine.core.on_state(st, round(now * 1e9))
                if frame is not None:
                    self.engine.hub.broadcast(frame)
            if now >= next_position:
                next_position = now + POSITION_PERIOD_S
                with self._lock:
                    self.engine.hub.broadcast(self.state())
            self._wake.wait(max(0.0, min(wait, next_position - self.clock())))
            self._wake.clear()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-display --replay", description=__doc__)
    ap.add_argument("--replay", required=True, metavar="FILE", help="a trial's trial.mcap")
    ap.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real speed)")
    ap.add_argument("--paused", action="store_true", help="start paused")
    ap.add_argument("--start-s", type=float, default=None, help="start at this trial time")
    ap.add_argument(
        "--refresh-hz", type=float, default=None, help="show at this rate instead of the trial's"
    )
    ap.add_argument("--host", default=None)
    ap.add_argument("--port", type=int, default=None)
    ap.add_argument("--theme", choices=["road", "offroad"], default=None)
    a = ap.parse_args(argv)
    path = Path(a.replay)
    try:
        cfg, states, events = load_trial(path)
    except (OSError, ValueError) as exc:
        print(f"masc-display: {exc}", file=sys.stderr)
        return 2
    if a.refresh_hz is not None:
        cfg = cfg.model_copy(update={"refresh_hz": a.refresh_hz})
        cfg = TrialConfig.model_validate(cfg.model_dump())
    p = display_params.load()
    host = a.host or p.server.host
    port = a.port if a.port is not None else p.server.port
    track = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    core = DisplayCore(cfg, p, track, mode="replay", theme=a.theme)
    core.set_events(events)
    engine = Engine(core)
    replay = Replay(engine, states, a.speed)
    engine.replay = replay.command
    # the first frame, on the recording's refresh grid (its anchor is the first state)
    with engine.lock:
        core.on_state(states[0], time.monotonic_ns())
    replay.next_i = 1
    if a.start_s is not None:
        replay.command("seek", a.start_s)
    if not a.paused:
        replay.command("play", None)
    try:
        sock = bind(host, port)
    except OSError as exc:
        print(f"masc-display: cannot serve {url(host, port)}: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    th = threading.Thread(target=replay.run, args=(stop,), name="replay", daemon=True)
    th.start()
    summary = {
        "trial_id": cfg.trial_id,
        "track": cfg.track,
        "refresh_hz": cfg.refresh_hz,
        "t_s": [states[0].header.t_sim_s, states[-1].header.t_sim_s],
        "states": len(states),
        "obstacle_hits": sum(1 for e in events if e.kind == "obstacle_hit"),
    }
    print(json.dumps(summary), file=sys.stderr)
    print(f"replay of {path} on {url(host, port)}", file=sys.stderr, flush=True)
    try:
        make_server(create_app(engine)).run(sockets=[sock])
    finally:
        stop.set()
        th.join(2.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
