"""The live hub on a real router (services/experimenter_api/hub.py): vehicle states and arbiter
outputs published at 100 Hz reach a page's queue at 20 Hz with the values of the very messages
they name; the last value is sent after the stream of messages stops; a liveliness token and the
emergency stop reach the page at once; a page's latency reports become figures."""

from __future__ import annotations

import asyncio
import itertools
import json
import threading
import time

import pytest
from masc_live_samples import arbiter, vehicle

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import EmergencyStop, unstamped
from services.experimenter_api.hub import LiveHub

pytestmark = pytest.mark.bus


def publish_for(endpoint: str, seconds: float, sent: dict) -> None:
    with open_session(BusArgs(connect=[endpoint])) as s:
        vb, ab = Bus(s, "vehicle", "live-1"), Bus(s, "arbiter", "live-1")
        vb.declare_alive()
        time.sleep(0.3)
        t0 = time.monotonic()
        k = 0
        while time.monotonic() - t0 < seconds:
            k += 1
            t = k * 0.01
            vs = vehicle(0, t, x=1.25 * t, y=0.1 * k % 3, trial="live-1")
            ao = arbiter(0, t, beta=0.3 + (k % 50) / 100, trial="live-1")
            sent[("vehicle", vb.publish("vehicle/state", vs, t))] = vs
            sent[("arbiter", ab.publish("arbiter/output", ao, t))] = ao
            time.sleep(max(0.0, t0 + t - time.monotonic()))
        eb = Bus(s, "experimenter_api", "")
        eb.publish("system/estop", EmergencyStop(header=unstamped(), active=True, reason="t"), 0.0)
        time.sleep(0.5)
        for b in (vb, ab, eb):
            b.close()


def test_hub_fans_out_20_hz_traces_of_the_bus(router):
    sent: dict = {}
    got: list[dict] = []
    with open_session(BusArgs(connect=[router])) as session:
        hub = LiveHub(session, lambda: "ok", lambda: False)
        hub.start()

        async def watch() -> str:
            _cid, client, hello = hub.add_client()
            pub = threading.Thread(target=publish_for, args=(router, 3.0, sent))
            pub.start()
            deadline = time.monotonic() + 12.0
            while time.monotonic() < deadline:
                try:
                    text = await asyncio.wait_for(client.queue.get(), 1.0)
                except TimeoutError:
                    if not pub.is_alive():
                        break
                    continue
                got.append(json.loads(text) | {"_t": time.monotonic()})
            pub.join()
            return hello

        hello = json.loads(asyncio.run(watch()))
        hub.close()
    assert hello["type"] == "hello" and hello["health"]["bus"] == "ok"
    traces = [m for m in got if m["type"] == "trace"]
    # 3 s at 20 Hz (the first messages after the subscription, the trailing one after the end)
    assert 50 <= len(traces) <= 63, len(traces)
    gaps = [b["_t"] - a["_t"] for a, b in itertools.pairwise(traces)]
    assert min(gaps) > 0.035, min(gaps)
    # the very first samples may come before the first message of one of the two publishers has
    # arrived (a loaded machine; the two are sent back to back, either may arrive first): from
    # then on every sample carries the newest of both
    for key in ("vehicle/state", "arbiter/output"):
        without = [i for i, tr in enumerate(traces) if key not in tr["src"]]
        assert without == list(range(len(without))) and len(without) <= 2, (key, without)
    for tr in traces:
        if "vehicle/state" in tr["src"]:  # the vehicle's state names the trial
            assert tr["trial"] == "live-1"
            vs = sent[("vehicle", tr["src"]["vehicle/state"]["seq"])]
            assert tr["x_m"] == pytest.approx(vs.x_m, abs=1e-3)
            assert tr["speed_mps"] == pytest.approx(vs.u_mps, abs=1e-3)
        if "arbiter/output" in tr["src"]:
            ao = sent[("arbiter", tr["src"]["arbiter/output"]["seq"])]
            assert tr["beta"] == pytest.approx(ao.beta, abs=1e-4)
    # the last sample is the last message published
    assert traces[-1]["src"]["vehicle/state"]["seq"] == max(k for s, k in sent if s == "vehicle")
    kinds = [m["type"] for m in got]
    assert "trial" in kinds and "estop" in kinds
    assert kinds.index("estop") > kinds.index("trace")
    healths = [m for m in got if m["type"] == "health"]
    assert any(p["name"] == "vehicle" and p["alive"] for h in healths for p in h["processes"])
    assert healths[-1]["alerts"][0]["id"] == "estop"
    # latency reports: a sample drawn 5 ms ago
    ids = [tr["id"] for tr in traces[-5:]]
    assert hub.drawn([(i, 5.0) for i in ids], time.monotonic_ns()) == 5
    lat = hub.stats()["latency"]
    assert lat["samples"] == 5 and lat["receive_to_drawn_p50_ms"] > 5.0
