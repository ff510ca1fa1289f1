"""The Foxglove bridge during a real-time trial: a client speaking the Foxglove WebSocket
protocol finds every logged topic, each with a JSON Schema that validates every message it
receives (and the strict codec accepts them), and the 3D scene's topics; the layout kept in
docs/ refers to topics and fields that exist."""

from __future__ import annotations

import asyncio
import json
import math
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import jsonschema
import pytest

from masc.lab.trial import run_realtime
from masc.runtime.bus import free_port
from schemas import TOPICS, TrialConfig, VehicleState, decode
from services.foxglove_bridge.bridge import LOGGED, SCENE_TOPICS
from services.foxglove_bridge.params import load
from services.foxglove_bridge.scene import (
    obstacles,
    quaternion,
    road_lines,
    track_scene,
    vehicle_scene,
    vehicle_transform,
)
from world.track import load_track

LAYOUT = Path(__file__).resolve().parents[3] / "docs" / "foxglove_layout.json"
#: topics that carry data every second or faster in this trial
PERIODIC = ["vehicle/state", "wheel/state", "wheel/command", "driver/torque", "arbiter/output",
            "autonomy/plan", "autonomy/speed_limit", "workload/estimate", "system/status",
            "system/processes", "display/status", "trial/control"]  # fmt: skip


async def watch(url: str, seconds: float) -> tuple[dict, dict[int, list[bytes]], list[dict]]:
    import websockets

    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"],
                                  max_size=2**24) as ws:  # fmt: skip
        channels: dict[int, dict] = {}
        got: dict[int, list[bytes]] = {}
        end = time.monotonic() + seconds
        subscribed = set()
        statuses: list[dict] = []
        while time.monotonic() < end:
            try:
                m = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            if isinstance(m, str):
                d = json.loads(m)
                if d["op"] == "status":  # the server refusing a request (an unknown channel)
                    statuses.append(d)
                elif d["op"] == "advertise":
                    new = [c for c in d["channels"] if c["id"] not in subscribed]
                    for c in new:
                        channels[c["id"]] = c
                        subscribed.add(c["id"])
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in new]}))  # fmt: skip
            elif m[0] == 1:  # message data: opcode, subscription id, log time, payload
                _, sub, _ = struct.unpack_from("<BIQ", m, 0)
                got.setdefault(sub, []).append(m[13:])
        return channels, got, statuses


@pytest.mark.bus
@pytest.mark.slow
def test_every_logged_topic_with_a_schema_that_validates_it(tmp_path):
    port = free_port()
    cfg = TrialConfig(trial_id="fox", track="gen:3:450", driver="preview", autonomy="geometric",
                      obstacles=True, obstacle_count=1, urgency="low", max_time_s=30.0)  # fmt: skip
    args = {"foxglove_bridge": ["--port", str(port)], "display": ["--port", str(free_port())],
            "surveillance_page": ["--port", str(free_port())]}  # fmt: skip
    done = threading.Event()
    result = {}

    def trial():
        try:
            result["r"] = run_realtime(cfg, tmp_path, process_args=args)
        finally:
            done.set()

    th = threading.Thread(target=trial)
    th.start()
    try:
        url = f"ws://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                channels, got, statuses = asyncio.run(watch(url, 12.0))
                break
            except OSError:
                assert time.monotonic() < deadline and not done.is_set(), "no bridge"
                time.sleep(0.3)
    finally:
        th.join(120)
    by_topic = {c["topic"]: c for c in channels.values()}
    assert set(LOGGED) <= set(by_topic), sorted(set(LOGGED) - set(by_topic))
    assert set(SCENE_TOPICS) <= set(by_topic)
    for key in LOGGED:
        c = by_topic[key]
        assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema"
        assert c["schemaName"] == TOPICS[key].type.__name__
        schema = json.loads(c["schema"])
        validator = jsonschema.Draft202012Validator(schema)
        for payload in got.get(c["id"], []):
            validator.validate(json.loads(payload))
            decode(TOPICS[key], payload)  # and the strict codec agrees
    counts = {k: len(got.get(by_topic[k]["id"], [])) for k in LOGGED}
    missing = [k for k in PERIODIC if counts[k] == 0]
    assert not missing, (missing, counts, statuses)
    assert statuses == []  # the server refused no subscription
    assert counts["vehicle/state"] > 300
    for t in SCENE_TOPICS:
        assert got.get(by_topic[t]["id"]), t
    assert "r" in result


async def first_advertise(url: str, deadline: float) -> tuple[list[str], list[dict]]:
    """Connect the moment the port opens; the topics of the server's first advertise, and the
    status messages that answer a subscription to all of them."""
    import websockets

    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=2**24)
            break
        except OSError:
            assert time.monotonic() < deadline, "the bridge never served"
            await asyncio.sleep(0.002)
    async with ws:
        while True:
            d = json.loads(await asyncio.wait_for(ws.recv(), 10.0))
            if d["op"] == "advertise":
                break
        subs = [{"id": c["id"], "channelId": c["id"]} for c in d["channels"]]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        statuses = []
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            try:
                m = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                continue
            if isinstance(m, str) and json.loads(m)["op"] == "status":
                statuses.append(json.loads(m))
        return [c["topic"] for c in d["channels"]], statuses


@pytest.mark.bus
def test_a_client_connecting_as_the_port_opens_finds_every_channel(router):
    """Every channel exists before the server accepts a connection: a viewer that connects at
    once (a test, a lab's dashboard reconnecting) is not told of channels the server does not
    know yet and refused its subscriptions to them."""
    port = free_port()
    p = subprocess.Popen([sys.executable, "-m", "services.foxglove_bridge", "--port", str(port),
                          "--connect", router], stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        url = f"ws://127.0.0.1:{port}"
        topics, statuses = asyncio.run(first_advertise(url, time.monotonic() + 60))
    finally:
        p.terminate()
        p.wait(10)
    assert set(LOGGED) | set(SCENE_TOPICS) <= set(topics)
    assert statuses == []


def test_scene_entities():
    p = load()
    tr = load_track("gen:3:450", True, 1)
    centre, left, right = road_lines(tr, p.line_step_m)
    assert len(centre) == len(left) == math.ceil(tr.length_m / p.line_step_m) + 1
    for (cx, cy), (lx, ly), (rx, ry) in zip(centre, left, right, strict=True):
        assert math.hypot(lx - cx, ly - cy) == pytest.approx(10.0)
        assert math.hypot(rx - cx, ry - cy) == pytest.approx(10.0)
    assert obstacles(tr, {0}) == [(*tr.obstacle_xy()[0], True)]
    assert obstacles(tr, set())[0][2] is False
    # a quarter turn left about z
    x, y, z, w = quaternion(math.pi / 2)
    assert (x, y, z, w) == pytest.approx((0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)))
    # nose down is a positive rotation about the body's y (left) axis, right side down about x
    assert quaternion(0.0, 0.2)[1] > 0 and quaternion(0.0, 0.0, 0.2)[0] > 0
    # the messages build (the SDK encodes them as protobuf)
    st = VehicleState.neutral(x_m=3.0, y_m=4.0, yaw_rad=0.3)
    for msg in (track_scene(tr, p, {0}), vehicle_scene(p), vehicle_transform(st)):
        assert len(msg.encode()) > 10


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_refers_to_topics_and_fields_that_exist():
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    assert sorted(_leaves(layout["layout"])) == sorted(panels)
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    paths += [c["xAxisPath"]["value"] for c in panels.values() if "xAxisPath" in c]
    assert len(paths) >= 8
    for path in paths:
        topic, field = path.split(".", 1)
        assert topic in LOGGED, path
        assert field.split(".")[0] in TOPICS[topic].type.model_fields, path
    raw = [c["topicPath"] for c in panels.values() if "topicPath" in c]
    assert raw and all(t in LOGGED for t in raw)
    three_d = [c for k, c in panels.items() if k.startswith("3D!")]
    assert three_d and set(three_d[0]["topics"]) <= set(SCENE_TOPICS)
