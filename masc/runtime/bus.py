"""Bus runtime shared by every service: Zenoh sessions from flags, validated publish/subscribe,
liveliness tokens, health reporting.

Rules it enforces (architecture guide, "Zenoh hygiene"): one session per process opened from the
same flags everywhere (`--mode/--connect/--listen/--config`), explicit endpoints, multicast scouting
off; subscriber callbacks only append raw samples to a bounded deque (a slow consumer drops its
oldest samples instead of stalling the Zenoh thread); decoding and validation happen in the
consumer's loop, where rejected payloads are counted per key and reason and never forwarded.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import json
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from masc.runtime.stamp import stamp
from schemas import TOPICS, Message, Rejected, SeqCheck, decode, encode

DEFAULT_NAMESPACE = "masc"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

_log_initialised = False
_ALIVE = "\x00alive"  # marker in the raw queue: a (re)started service declared its token


def _init_log(default: str = "error") -> None:
    global _log_initialised
    if not _log_initialised:
        zenoh.init_log_from_env_or(default)
        _log_initialised = True


def add_bus_args(p: argparse.ArgumentParser) -> None:
    """The same bus flags in every program."""
    g = p.add_argument_group("bus")
    g.add_argument("--mode", dest="zmode", choices=["client", "peer", "router"], default="client")
    g.add_argument(
        "--connect", action="append", default=[], help="endpoint, e.g. tcp/127.0.0.1:7447"
    )
    g.add_argument("--listen", action="append", default=[], help="endpoint to listen on")
    g.add_argument("--config", dest="zconfig", default=None, help="Zenoh JSON5 config file")
    g.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="key prefix (default masc)")
    g.add_argument("--pki", default=None, help="lab PKI folder (masc certs): mutual TLS, ACL")
    g.add_argument("--tls-identity", default=None, help="this process's certificate in --pki")


@dataclass
class BusArgs:
    mode: str = "client"
    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    config: str | None = None
    namespace: str = DEFAULT_NAMESPACE
    #: lab PKI folder: TLS only, mutual; a router also enforces the access control
    pki: str | None = None
    #: the certificate of --pki this process connects with
    tls_identity: str | None = None

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> BusArgs:
        return cls(ns.zmode, list(ns.connect), list(ns.listen), ns.zconfig, ns.namespace,
                   getattr(ns, "pki", None), getattr(ns, "tls_identity", None))  # fmt: skip

    def with_identity(self, identity: str) -> BusArgs:
        """The same bus for another process (its own certificate where there is a PKI)."""
        return dataclasses.replace(self, tls_identity=identity) if self.pki else self

    def or_identity(self, identity: str) -> BusArgs:
        """This process's certificate: the one given, else its bus identity's."""
        return self if self.tls_identity else self.with_identity(identity)

    def argv(self) -> list[str]:
        out = ["--mode", self.mode, "--namespace", self.namespace]
        for e in self.connect:
            out += ["--connect", e]
        for e in self.listen:
            out += ["--listen", e]
        if self.config:
            out += ["--config", self.config]
        if self.pki:
            out += ["--pki", self.pki]
        if self.tls_identity:
            out += ["--tls-identity", self.tls_identity]
        return out


#: a client's connection retries: first after 100 ms, growing by a quarter, at least 4 a second
CONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 250, "period_increase_factor": 1.25}


def zenoh_config(args: BusArgs) -> zenoh.Config:
    """Build a Zenoh config: explicit endpoints, multicast scouting off, clients that wait for
    their router instead of failing at start (reliability guide: default clients exit at once)."""
    conf = zenoh.Config.from_file(args.config) if args.config else zenoh.Config()
    conf.insert_json5("mode", json.dumps(args.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    elif args.mode == "client" and not args.config:
        conf.insert_json5("connect/endpoints", json.dumps([DEFAULT_ENDPOINT]))
    if args.mode != "router":
        conf.insert_json5("connect/timeout_ms", "-1")
        conf.insert_json5("connect/exit_on_failure", "false")
        # retry soon: a process started with its router (the launcher starts them together)
        # is on the bus within 0.25 s of the router's listening, not after Zenoh's default
        # 1 s, 2 s, 4 s back-off; a restarted router is found again within 0.25 s
        conf.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    if args.pki:
        from masc.runtime.security import client_config, router_config

        pki = Path(args.pki)
        if args.mode == "router":
            sec = router_config(pki, args.namespace)
        elif args.tls_identity is None:
            raise ValueError("--pki needs --tls-identity (the certificate this process uses)")
        else:
            sec = client_config(pki, args.tls_identity)
        for k, v in sec["transport"]["link"].items():
            conf.insert_json5(f"transport/link/{k}", json.dumps(v))
        if "access_control" in sec:
            conf.insert_json5("access_control", json.dumps(sec["access_control"]))
    return conf


def open_session(args: BusArgs) -> zenoh.Session:
    if args.pki and args.mode == "router":
        from masc.runtime.security import ACL_LOG

        _init_log(f"error,{ACL_LOG}")  # what the access control refused is in the router's log
    _init_log()
    return zenoh.open(zenoh_config(args))


class Publisher:
    """Publishes one key; stamps the envelope (seq, monotonic and simulated time, source)."""

    def __init__(self, bus: Bus, key: str) -> None:
        self.spec = TOPICS[key]
        if not self.spec.may_publish(bus.service):
            raise PermissionError(f"service {bus.service!r} may not publish {key!r}")
        self.key = key
        self.bus = bus
        self.seq = 0
        self._pub = bus.session.declare_publisher(f"{bus.namespace}/{key}")

    def put(self, msg: Message, t_sim_s: float, trial_id: str | None = None) -> int:
        """Stamp and send; `trial_id` overrides the bus's current trial (a long-lived service
        reports on an attempt it is prepared for while it still runs between attempts)."""
        self.seq += 1
        t_ns = time.monotonic_ns()
        stamp(
            msg,
            seq=self.seq,
            t_sim_s=t_sim_s,
            t_mono_ns=t_ns + self.bus.clock_offset(t_ns) if self.bus.clock_offset else t_ns,
            trial_id=self.bus.trial_id if trial_id is None else trial_id,
            source=self.bus.service,
        )
        self._pub.put(encode(msg))
        return self.seq

    def undeclare(self) -> None:
        self._pub.undeclare()


@dataclass
class Received:
    key: str
    msg: Message
    t_recv_mono_ns: int


class Inbox:
    """Subscription to several keys. The Zenoh callback only appends (key, bytes, t) to a bounded
    deque; `poll()` decodes, validates, checks sequence numbers and returns accepted messages."""

    def __init__(
        self, bus: Bus, keys: Iterable[str], maxlen: int = 4096, any_trial: bool = False
    ) -> None:
        """`any_trial`: accept messages of every trial (control and recording), not only those
        of the bus's current trial id."""
        self.bus = bus
        self.keys = list(keys)
        self.any_trial = any_trial
        self._raw: collections.deque[tuple[str, bytes, int]] = collections.deque(maxlen=maxlen)
        self.rejected: dict[str, int] = collections.Counter()
        self.reasons: dict[tuple[str, str], int] = collections.Counter()
        self.seqs = SeqCheck()
        self.last_seq: dict[str, int] = {}
        self.restarts: dict[str, int] = {}  # incarnations seen per source (first one counts 1)
        self.dropped = 0  # raw samples the bounded queue let go when it overflowed
        self.other_trial = 0  # messages of another attempt, not forwarded
        self.arrived = threading.Event()
        self._subs = []
        prefix = f"{bus.namespace}/"
        for key in self.keys:
            if key not in TOPICS:
                raise KeyError(f"unknown topic {key!r}")

            def cb(sample: zenoh.Sample, _key: str = key) -> None:
                if len(self._raw) == self._raw.maxlen:
                    self.dropped += 1
                self._raw.append((_key, sample.payload.to_bytes(), time.monotonic_ns()))
                self.arrived.set()

            self._subs.append(bus.session.declare_subscriber(prefix + key, cb))
        # A restarted publisher starts its sequence numbers again: its new liveliness token (which
        # travels the same path as its data, ahead of it) resets the bookkeeping for that source.
        alive_prefix = f"{bus.namespace}/alive/"

        def on_alive(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                name = str(sample.key_expr)[len(alive_prefix) :].partition("/")[0]
                self._raw.append((_ALIVE, name.encode(), time.monotonic_ns()))

        self._subs.append(
            bus.session.liveliness().declare_subscriber(alive_prefix + "**", on_alive)
        )

    def poll(self) -> list[Received]:
        out: list[Received] = []
        while True:
            try:
                key, payload, t = self._raw.popleft()
            except IndexError:
                break
            if key == _ALIVE:
                source = payload.decode()
                for k in self.keys:
                    self.seqs.reset(k, source)
                self.restarts[source] = self.restarts.get(source, 0) + 1
                continue
            try:
                msg = decode(TOPICS[key], payload)
                trial = self.bus.trial_id
                scoped = not (self.any_trial or TOPICS[key].any_trial)
                if trial and scoped and msg.header.trial_id != trial:
                    # another attempt's message (one in flight at an attempt's start): not bad
                    # input, not forwarded, counted apart
                    self.other_trial += 1
                    continue
                self.seqs.check(key, msg)
            except Rejected as exc:
                self.rejected[key] += 1
                self.reasons[(key, exc.reason)] += 1
                continue
            self.last_seq[key] = msg.header.seq
            out.append(Received(key, msg, t))
        self.arrived.clear()
        return out

    def undeclare(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []


class Bus:
    """A service's view of the bus: its name, trial id, namespace and one Zenoh session."""

    def __init__(
        self, session: zenoh.Session, service: str, trial_id: str = "", namespace: str = "masc"
    ) -> None:
        self.session = session
        self.service = service
        self.trial_id = trial_id
        self.namespace = namespace
        self._pubs: dict[str, Publisher] = {}
        self._token: zenoh.LivelinessToken | None = None
        #: this host's offset to the lab's time base (masc.runtime.timebase.HostClock.offset_ns):
        #: headers carry publish times on the time base (None: this host is the reference)
        self.clock_offset: Callable[[int], int] | None = None

    def publisher(self, key: str) -> Publisher:
        if key not in self._pubs:
            self._pubs[key] = Publisher(self, key)
        return self._pubs[key]

    def publish(self, key: str, msg: Message, t_sim_s: float, trial_id: str | None = None) -> int:
        return self.publisher(key).put(msg, t_sim_s, trial_id)

    def inbox(self, keys: Iterable[str], maxlen: int = 4096, any_trial: bool = False) -> Inbox:
        return Inbox(self, keys, maxlen, any_trial)

    def declare_alive(self, process: str | None = None) -> None:
        """Liveliness token `<ns>/alive/<service>/<process>` (process: the process-table name,
        by default the service's): presence, not a watchdog. A new token of a service resets
        the sequence bookkeeping of its messages in every inbox (a restarted publisher counts
        from 1 again)."""
        self.undeclare_alive()
        self._token = self.session.liveliness().declare_token(
            f"{self.namespace}/alive/{self.service}/{process or self.service}"
        )

    def undeclare_alive(self) -> None:
        if self._token is not None:
            with contextlib.suppress(Exception):
                self._token.undeclare()
            self._token = None

    def watch_alive(
        self, callback: Callable[[str, bool], None], processes: bool = False
    ) -> zenoh.Subscriber:
        """Call callback(service, present) on liveliness changes (history included); with
        `processes`, callback(process-table name, present)."""
        prefix = f"{self.namespace}/alive/"

        def cb(sample: zenoh.Sample) -> None:
            service, _, process = str(sample.key_expr)[len(prefix) :].partition("/")
            callback(
                process or service if processes else service, sample.kind == zenoh.SampleKind.PUT
            )

        return self.session.liveliness().declare_subscriber(prefix + "**", cb, history=True)

    def published_seqs(self) -> dict[str, int]:
        return {k: p.seq for k, p in self._pubs.items()}

    def close(self) -> None:
        self.undeclare_alive()
        for p in self._pubs.values():
            with contextlib.suppress(Exception):
                p.undeclare()
        self._pubs.clear()


def free_port() -> int:
    """A free TCP port on loopback (tests and single-host runs pick their router port)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
