"""The launcher: starts a Zenoh router and each process a profile places on this host as its own
OS process, watches them, restarts crashed ones per the profile's policy, and stops everything
cleanly (SIGTERM, then SIGKILL after a grace period).

Which processes exist, and how each is started, comes from the process table it is given
(``masc.runtime.processes``); the launcher itself names no service.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from masc.runtime.bus import Bus, BusArgs, Inbox
from masc.runtime.config import REPO_ROOT
from masc.runtime.heartbeat import HUNG_AFTER_S, SUPERVISOR, Beat, late_after
from masc.runtime.processes import ProcessEntry, Profile, load_profile
from schemas import ProcessInfo, TrialConfig

STOP_GRACE_S = 3.0
#: how long the launcher waits for its router to listen before it starts the other processes
ROUTER_START_S = 5.0
#: no heartbeat of any process of this host for this long: the bus is silent, not a process hung
BUS_SILENT_S = 0.5
_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> Callable[[], None]:
    """A `preexec_fn` that has the kernel send `sig` to the child when the thread that started
    it exits (prctl PR_SET_PDEATHSIG): a supervisor killed with -9 takes its processes with it,
    the services get SIGTERM and put the wheel torque to zero on their way out. Start children
    from a long-lived thread (the main thread of a supervisor process, never a web server's
    worker thread)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)

    def pre() -> None:
        if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG)")

    return pre


def with_port(endpoint: str, port: int | None) -> str:
    if port is None:
        return endpoint
    head, _, _ = endpoint.rpartition(":")
    return f"{head}:{port}"


def tls_endpoint(endpoint: str) -> str:
    """The TLS form of a TCP endpoint (`tcp/10.0.0.1:7447` -> `tls/10.0.0.1:7447`)."""
    proto, sep, rest = endpoint.partition("/")
    return f"tls/{rest}" if sep and proto == "tcp" else endpoint


def local_endpoint(endpoint: str) -> str:
    """The endpoint a process on the router's own host connects to: a router listening on every
    interface (0.0.0.0, [::]) is reached on loopback."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]"):
        host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
    return f"{proto}/{host}:{port}"


def tcp_reachable(endpoint: str, timeout_s: float = 1.0) -> str | None:
    """None when a TCP connection to `endpoint` (tcp/HOST:PORT) opens, else why not."""
    import socket

    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        return None  # not a TCP endpoint: left to Zenoh
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return None
    except OSError as exc:
        return exc.strerror or type(exc).__name__


@dataclass
class Proc:
    name: str
    argv: list[str]
    log_path: Path
    restart: str = "on-failure"
    max_restarts: int = 3
    popen: subprocess.Popen | None = None
    state: str = "starting"
    restarts: int = 0
    exit_code: int | None = None
    hangs: int = 0
    #: the last heartbeat of this incarnation (monotonic s), None before its first
    beat_at: float | None = None
    late_after: float = HUNG_AFTER_S
    next_restart: float = 0.0
    history: list[tuple[float, str]] = field(default_factory=list)

    def info(self) -> ProcessInfo:
        pid = self.popen.pid if self.popen is not None else None
        return ProcessInfo(
            name=self.name,
            pid=pid,
            state=self.state,  # type: ignore[arg-type]
            restarts=self.restarts,
            exit_code=self.exit_code,
            hangs=self.hangs,
        )


class Launcher:
    """Starts this host's share of a profile: the processes a trial of `cfg` needs, or with
    `cfg=None` every process the host's roles may need (long-lived for a session: each attempt's
    configuration reaches them over the bus).

    `table` is the process table; `host` the profile host this launcher stands for (None: the
    whole profile on this machine); `process_args` extra flags per process name (tests: ports).
    """

    def __init__(
        self,
        profile: Profile,
        table: Sequence[ProcessEntry],
        cfg: TrialConfig | None,
        workdir: Path,
        run_mode: str = "realtime",
        port: int | None = None,
        process_args: dict[str, list[str]] | None = None,
        host: str | None = None,
        connect: Sequence[str] | None = None,
        run_router: bool | None = None,
        pki: str | Path | None = None,
    ) -> None:
        """`connect`: the router endpoints this host's processes connect to (default: the
        profile's); `run_router`: whether this launcher starts the router (default: when the
        profile places it on this host; False where it runs under a unit of its own); `pki`: a
        lab PKI folder (`masc certs`): every link mutual TLS, each process its own certificate,
        the router's access control."""
        self.profile = profile
        self.table = list(table)
        self.cfg = cfg
        self.workdir = Path(workdir)
        self.run_mode = run_mode
        self.port = port
        self.host = host
        router = profile.router
        listen = router.listen if router else ["tcp/127.0.0.1:7447"]
        self.router_endpoints = [with_port(e, port) for e in listen]
        self.pki = str(pki) if pki is not None else None
        if self.pki:
            self.router_endpoints = [tls_endpoint(e) for e in self.router_endpoints]
        here = router is not None and (host is None or router.host == host)
        self.run_router = here if run_router is None else run_router and router is not None
        if connect:
            endpoints = list(connect)
        elif here or router is None or not router.connect:
            endpoints = [local_endpoint(e) for e in self.router_endpoints]
        else:
            endpoints = [with_port(e, port) for e in router.connect]
        if self.pki:
            endpoints = [tls_endpoint(e) for e in endpoints]
        self.bus_args = BusArgs(mode="client", connect=endpoints, pki=self.pki,
                                tls_identity="runner" if self.pki else None)  # fmt: skip
        self.entries = [
            e
            for e in profile.select(self.table, cfg, host)
            if run_mode == "realtime" or not e.realtime_only
        ]
        self.procs: list[Proc] = []
        self.router: Proc | None = None
        self.logs = self.workdir / "logs"
        self.cfg_path = self.workdir / "trial_config.json"
        self.process_args = process_args or {}
        self._beats: Inbox | None = None
        self._beat: Beat | None = None
        self._any_beat_at = 0.0

    def attach(self, bus: Bus) -> None:
        """Watch the processes' heartbeats on `bus` (a hung process is killed and restarted) and
        publish the supervisor's own (the torque path stops when it stops)."""
        if self._beats is None:
            self._beats = bus.inbox(("system/heartbeat",), any_trial=True)
            self._beat = Beat(bus, SUPERVISOR)

    @property
    def core_names(self) -> list[str]:
        """Bus identities of the cores this launcher starts (what a trial runner waits for:
        their liveliness tokens, and in lockstep their acknowledgements)."""
        return [e.bus_name for e in self.entries if e.kind == "core"]

    def argv(self, e: ProcessEntry) -> list[str]:
        extra = [*self.profile.override(e.name).args, *self.process_args.get(e.name, [])]
        cfg = ["--trial-config", str(self.cfg_path)] if self.cfg is not None else []
        common = [*cfg, *self.bus_args.with_identity(e.bus_name).argv()]
        if e.kind == "program":
            return [sys.executable, "-m", e.module, *common, *extra]
        return [
            sys.executable,
            "-m",
            "masc.runtime.service",
            e.module,
            "--name",
            e.name,
            "--identity",
            e.bus_name,
            "--run",
            self.run_mode,
            *common,
            *extra,
        ]

    def start(self) -> None:
        self.logs.mkdir(parents=True, exist_ok=True)
        if self.cfg is not None:
            self.cfg_path.write_text(self.cfg.model_dump_json(indent=2))
        if self.run_router:
            argv = [sys.executable, "-m", "masc.runtime.router"]
            for ep in self.router_endpoints:
                argv += ["--listen", ep]
            if self.pki:
                argv += ["--pki", self.pki]
            self.router = Proc("router", argv, self.logs / "router.log")
            log = self.router.log_path
            before = log.stat().st_size if log.exists() else 0  # the log is appended to
            self._spawn(self.router)
            self._await_router(before, ROUTER_START_S)
        policy = self.profile.restart
        for e in self.entries:
            o = self.profile.override(e.name)
            self.procs.append(
                Proc(
                    e.name,
                    self.argv(e),
                    self.logs / f"{e.name}.log",
                    restart=o.restart or policy.policy,
                    max_restarts=policy.max_restarts if o.max_restarts is None else o.max_restarts,
                )
            )
        for p in self.procs:
            self._spawn(p)

    def _await_router(self, offset: int, timeout_s: float) -> bool:
        """Wait (at most `timeout_s`) until the router says it listens: the processes started
        after it then find it at their first try instead of competing with it for the CPU
        while it starts and retrying. False if it did not say so in time (they retry on)."""
        assert self.router is not None and self.router.popen is not None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and self.router.popen.poll() is None:
            try:
                with open(self.router.log_path, "rb") as fh:
                    fh.seek(offset)
                    if b"router listening" in fh.read():
                        return True
            except OSError:
                pass
            time.sleep(0.01)
        return False

    def _spawn(self, p: Proc) -> None:
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        # where a process runs, for what it does per host (the time base: the sim host's clock
        # is the reference, every other host estimates its offset to it)
        env["MASC_HOST"] = self.host or "local"
        env["MASC_ROLES"] = ",".join(sorted(self.profile.roles_of(self.host)))
        fh = open(p.log_path, "ab")  # noqa: SIM115 - owned by the child
        p.popen = subprocess.Popen(
            p.argv,
            stdout=fh,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=str(REPO_ROOT),
            start_new_session=True,  # a Ctrl-C in the terminal reaches the supervisor only
            preexec_fn=die_with_parent(),
        )
        fh.close()
        p.state = "running"
        p.exit_code = None
        p.beat_at = None
        p.history.append((time.monotonic(), "started"))

    def poll(self) -> list[ProcessInfo]:
        """Check every process; kill hung ones (once they have begun to beat: no heartbeat for
        HUNG_AFTER_S plus what the last beat announced it would be busy for); restart crashed
        ones per policy. Returns the table."""
        now = time.monotonic()
        if self._beat is not None:
            self._beat()
        if self._beats is not None:
            by_name = {p.name: p for p in self.procs}
            for r in self._beats.poll():
                p = by_name.get(getattr(r.msg, "process", ""))
                if p is not None and p.popen is not None and r.msg.pid == p.popen.pid:  # type: ignore[attr-defined]
                    p.beat_at = r.t_recv_mono_ns / 1e9
                    p.late_after = late_after(r.msg.busy_s)  # type: ignore[attr-defined]
                    self._any_beat_at = p.beat_at
            # The beats travel through the router: when none of this host's processes is heard
            # (a cut link to another host's router, a stalled router), the bus is what stopped,
            # not they; with two or more processes beating, a hang is judged only while some
            # other beat still gets through (one process alone: its silence is its hang).
            beating = sum(1 for p in self.procs if p.beat_at is not None and p.state == "running")
            bus_ok = beating < 2 or now - self._any_beat_at < BUS_SILENT_S
            for p in self.procs:
                if (
                    bus_ok
                    and p.state == "running"
                    and p.beat_at is not None
                    and now - p.beat_at > p.late_after
                    and p.popen is not None
                    and p.popen.poll() is None
                ):
                    p.hangs += 1
                    p.history.append((now, "hung"))
                    p.popen.kill()  # SIGKILL: a stopped process cannot handle SIGTERM
                    p.popen.wait()
        for p in ([self.router] if self.router else []) + self.procs:
            if p.popen is None:
                continue
            rc = p.popen.poll()
            if p.state == "running" and rc is not None:
                p.exit_code = rc
                p.state = "exited" if rc == 0 else "crashed"
                p.history.append((now, p.state))
                if (
                    p.state == "crashed"
                    and p.restart == "on-failure"
                    and p.restarts < p.max_restarts
                ):
                    p.state = "restarting"
                    p.next_restart = now + min(4.0, 0.5 * 2**p.restarts)
            if p.state == "restarting" and now >= p.next_restart:
                p.restarts += 1
                self._spawn(p)
        return self.states()

    def states(self) -> list[ProcessInfo]:
        return [p.info() for p in ([self.router] if self.router else []) + self.procs]

    def proc(self, name: str) -> Proc:
        for p in ([self.router] if self.router else []) + self.procs:
            if p.name == name:
                return p
        raise KeyError(name)

    def signal(self, name: str, sig: int) -> None:
        p = self.proc(name)
        if p.popen is not None and p.popen.poll() is None:
            os.kill(p.popen.pid, sig)

    def stop(self, grace_s: float = STOP_GRACE_S) -> dict[str, int | None]:
        """SIGTERM every service (then the router), SIGKILL what is left after the grace."""
        order = [*self.procs, *([self.router] if self.router else [])]
        for group in (self.procs, [self.router] if self.router else []):
            for p in group:
                if p.popen is not None and p.popen.poll() is None:
                    try:
                        os.kill(p.popen.pid, signal.SIGCONT)
                        p.popen.terminate()
                    except ProcessLookupError:
                        pass
            deadline = time.monotonic() + grace_s
            for p in group:
                if p.popen is None:
                    continue
                try:
                    p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.popen.kill()
                    p.popen.wait()
        codes = {}
        for p in order:
            p.state = "stopped"
            codes[p.name] = p.popen.returncode if p.popen is not None else None
        return codes

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


__all__ = [
    "Launcher",
    "Proc",
    "Profile",
    "load_profile",
    "local_endpoint",
    "tcp_reachable",
    "with_port",
]
