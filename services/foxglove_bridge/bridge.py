"""The Foxglove bridge process (the process table's `foxglove_bridge`):

    python -m services.foxglove_bridge [--trial-config FILE] [bus flags] [--host H] [--port P]

Long-lived: each attempt's track comes with the runner's `trial/control` prepare.

Serves a Foxglove WebSocket server (Foxglove, Lichtblick: "Open connection", Foxglove WebSocket,
ws://127.0.0.1:8766) with one channel per logged topic of the topic table, named like the
trial log's channels (`vehicle/state`, ...), JSON-encoded, with the type's JSON Schema; and the
scene: `/scene/track` (road, centre line, obstacles, red once hit), `/scene/vehicle` (a box in
the `vehicle` frame) and `/tf` (world -> vehicle).

The bus is subscribed only for what a Foxglove client has subscribed to, so the bridge costs
nothing while nobody watches. The SDK's callbacks only queue the request; the loop declares
and undeclares the bus subscriptions. A busy port is reported and the process stays up idle: a
viewer must not take the trial down.
"""

from __future__ import annotations

import argparse
import queue
import sys
import time
from pathlib import Path

import foxglove
from foxglove import Channel, Schema
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from foxglove.websocket import ChannelView, Client, ServerListener

from masc.runtime.bus import Bus, BusArgs, Inbox, add_bus_args, open_session
from masc.runtime.heartbeat import Beat
from masc.runtime.shell import StopFlag, joins
from schemas import TOPICS, TrialConfig, TrialControl, VehicleEvent, VehicleState, encode
from schemas.codec import json_schema_bytes
from world.track import load_track

from . import params as bridge_params
from .scene import track_scene, vehicle_scene, vehicle_transform

SERVICE = "foxglove_bridge"
LOGGED = tuple(k for k, s in TOPICS.items() if s.logged)
SCENE_TOPICS = ("/scene/track", "/scene/vehicle", "/tf")
#: bus keys the scene needs
SCENE_KEYS = ("vehicle/state", "vehicle/event")


class Listener(ServerListener):
    """Foxglove server callbacks: queue each subscription change (the SDK's thread must not
    wait on the bus)."""

    def __init__(self) -> None:
        self.changes: queue.SimpleQueue[tuple[str, int]] = queue.SimpleQueue()

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.changes.put((str(channel.topic), 1))

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.changes.put((str(channel.topic), -1))


def channels() -> dict[str, Channel]:
    """One JSON channel per logged topic, with its JSON Schema (as in the trial log)."""
    out = {}
    for key in LOGGED:
        spec = TOPICS[key]
        schema = Schema(
            name=spec.type.__name__, encoding="jsonschema", data=json_schema_bytes(spec)
        )
        out[key] = Channel(
            key,
            schema=schema,
            message_encoding="json",
            metadata={"rate_hz": repr(spec.rate_hz), "logged": "true"},
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-foxglove-bridge", description=__doc__)
    ap.add_argument("--trial-config", default=None, help="a first trial's configuration")
    ap.add_argument("--host", default=None, help="default: config host")
    ap.add_argument("--port", type=int, default=None, help="default: config port")
    add_bus_args(ap)
    a = ap.parse_args(argv)
    cfg = (
        TrialConfig.model_validate_json(Path(a.trial_config).read_text())
        if a.trial_config
        else TrialConfig()
    )
    p = bridge_params.load()
    host = a.host or p.host
    port = a.port if a.port is not None else p.port
    track = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    stop = StopFlag()
    stop.install()
    listener = Listener()
    # every channel before the server: a client connecting while they were being made was
    # advertised some the server did not know yet, and its subscriptions to them refused
    topics = channels()
    track_ch = SceneUpdateChannel("/scene/track")
    vehicle_ch = SceneUpdateChannel("/scene/vehicle")
    tf_ch = FrameTransformChannel("/tf")
    try:
        server = foxglove.start_server(name="MASC", host=host, port=port, server_listener=listener)
    except Exception as exc:  # the SDK raises its own error types for a taken port
        print(f"foxglove bridge: cannot serve ws://{host}:{port} ({exc})", file=sys.stderr)
        stop.event.wait()
        return 0
    print(f"foxglove bridge on ws://{host}:{port}", file=sys.stderr, flush=True)
    bus_args = BusArgs.from_namespace(a)
    subscribers: dict[str, int] = {}
    hit: set[int] = set()
    with open_session(bus_args) as session:
        bus = Bus(session, SERVICE, cfg.trial_id if a.trial_config else "", bus_args.namespace)
        bus.declare_alive()
        control = bus.inbox(("trial/control",), any_trial=True)
        beat = Beat(bus, SERVICE)
        inbox: Inbox | None = None
        wanted: set[str] = set()
        next_scene = 0.0
        next_pose = 0.0
        try:
            while not stop.set:
                beat()
                for r in control.poll():
                    msg = r.msg
                    c = joins(msg, bus.trial_id) if isinstance(msg, TrialControl) else None
                    if c is not None:
                        track = load_track(c.track, c.obstacles, c.obstacle_count)
                        bus.trial_id = msg.header.trial_id
                        hit.clear()
                        next_scene = 0.0
                changed = False
                while True:
                    try:
                        topic, d = listener.changes.get_nowait()
                    except queue.Empty:
                        break
                    subscribers[topic] = max(0, subscribers.get(topic, 0) + d)
                    changed = True
                if changed:
                    want = {k for k in LOGGED if subscribers.get(k, 0) > 0}
                    if any(subscribers.get(t, 0) > 0 for t in SCENE_TOPICS):
                        want |= set(SCENE_KEYS)
                    if want != wanted:
                        if inbox is not None:
                            inbox.undeclare()
                        inbox = bus.inbox(sorted(want)) if want else None
                        wanted = want
                        next_scene = 0.0
                now = time.monotonic()
                if inbox is not None:
                    for r in inbox.poll():
                        ch = topics.get(r.key)
                        if ch is not None and subscribers.get(r.key, 0) > 0:
                            ch.log(encode(r.msg))
                        if isinstance(r.msg, VehicleEvent) and r.msg.kind == "obstacle_hit":
                            if r.msg.obstacle_index is not None:
                                hit.add(r.msg.obstacle_index)
                                next_scene = 0.0
                        elif isinstance(r.msg, VehicleState) and now >= next_pose:
                            next_pose = now + 1.0 / p.vehicle_rate_hz
                            tf_ch.log(vehicle_transform(r.msg))
                if now >= next_scene:
                    next_scene = now + p.scene_period_s
                    if track_ch.has_sinks():
                        track_ch.log(track_scene(track, p, hit))
                    if vehicle_ch.has_sinks():
                        vehicle_ch.log(vehicle_scene(p))
                if inbox is not None:
                    inbox.arrived.wait(0.02)
                else:
                    time.sleep(0.05)
        finally:
            control.undeclare()
            if inbox is not None:
                inbox.undeclare()
            bus.close()
            server.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
