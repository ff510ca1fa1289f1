"""`masc doctor`: check this machine before a session with people.

Every check gives OK, WARN or FAIL and, when not OK, the fix in one line:

* ipopt, acados: a tiny solve with each NMPC backend, in a child process
  (services/autonomy/selfcheck.py, the same code as the end of `make setup`); a missing acados
  is a WARN unless config/nmpc.yaml selects it;
* casadi-files: every file of CasADi's wheel matches the sha256 of CasADi's own RECORD;
* router-port: the router's listen endpoints are free (default tcp/127.0.0.1:7447, `--port`);
* chromium: /usr/bin/chromium runs `--version` (the pages' browser);
* workload-model: var/workload/model.joblib loads as the live estimator loads it;
* disk: free space for logs in `--data DIR` (default runs/): WARN under 5 GiB, FAIL under 1 GiB;
* clock: NTP synchronisation (timedatectl, chronyc, else the kernel's adjtimex status);
* with `--profile NAME` (deploy/profiles/NAME.yaml), when a process asks for them:
  ``--wheel-backend g29|hardware`` -> g29 (evdev device vendor:product of config/wheel_gateway.yaml,
  read-write access, force feedback EV_FF with FF_CONSTANT); ``hardware`` -> can (the interface is
  up at the configured bitrate and torque-sensor frames arrive within `--can-timeout`);
  ``--eye-tracker lsl|tobii|pupil-labs`` -> eye-trackers (the adapter's SDK imports). No shipped
  profile runs an eye tracker yet, so that check is skipped for them.

`--json` prints exactly one JSON object on stdout (the human lines go to stderr). The exit status
is 1 when any check FAILs. Each check is a small function whose probes are parameters, so that
tests can fake every failure.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import importlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from services.autonomy import selfcheck as ic

REPO = ic.REPO
OK, WARN, FAIL = "OK", "WARN", "FAIL"
GIB = 1024**3
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
CHROMIUM = "/usr/bin/chromium"
EV_FF = 0x15  # linux/input-event-codes.h
FF_CONSTANT = 0x52  # linux/input.h
#: eye-tracker source (services/eyes/sources.py) -> (module it imports, package to install)
EYE_TRACKER_SDKS = {
    "lsl": ("mne_lsl", "mne-lsl"),
    "tobii": ("tobii_research", "tobii-research"),
    "pupil-labs": ("pupil_labs.realtime_api", "pupil-labs-realtime-api"),
}


@dataclass
class Check:
    name: str
    status: str
    detail: str
    fix: str = ""


def _split(name: str, status: str, message: str) -> Check:
    """A message of install_check ("problem. Fix: how") as a check with its fix apart."""
    problem, _, fix = message.partition(". Fix: ")
    return Check(name, status, problem, fix)


# --- the NMPC backends and CasADi's files ------------------------------------------------------
def check_ipopt(run: Callable[[str], ic.ProbeResult] = ic.run_probe) -> Check:
    res = run("ipopt")
    return Check("ipopt", OK, res.detail) if res.ok else _split("ipopt", FAIL, res.detail)


def check_acados(
    run: Callable[[str], ic.ProbeResult] = ic.run_probe, required: bool = False
) -> Check:
    res = run("acados")
    if res.ok:
        return Check("acados", OK, res.detail)
    if res.state == "missing":
        status = FAIL if required else WARN
        why = " and config/nmpc.yaml selects it" if required else " (optional backend)"
        return Check(
            "acados", status, f"{ic.ACADOS} is not installed{why}", ic.acados_missing_fix()
        )
    return _split("acados", FAIL, res.detail)


def check_casadi_files(verify: Callable[[], ic.RecordReport] = ic.verify_record) -> Check:
    rep = verify()
    if rep.error:
        return Check("casadi-files", FAIL, rep.error, ic.casadi_fix())
    if not rep.ok:
        return _split("casadi-files", FAIL, ic.record_broken_message(rep))
    shared = sorted({o for owners in rep.owners.values() for o in owners})
    note = f" ({len(rep.owners)} also shipped by {', '.join(shared)})" if shared else ""
    return Check(
        "casadi-files",
        OK,
        f"{rep.checked} files of {rep.name} {rep.version} match its RECORD{note}",
    )


def acados_required() -> bool:
    from services.autonomy.nmpc_model import load_nmpc_params

    return load_nmpc_params().backend == "acados"


# --- router port ----------------------------------------------------------------------------
def parse_endpoint(endpoint: str) -> tuple[str, str, int]:
    """``tcp/HOST:PORT`` -> (proto, host, port)."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    return proto, host.strip("[]"), int(port)


def try_bind(host: str, port: int) -> str | None:
    """None when a listener could bind host:port now, else the error."""
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as a listener would
        try:
            s.bind((host, port))
        except OSError as exc:
            return exc.strerror or str(exc)
    return None


def port_holder(port: int, proc: Path = Path("/proc")) -> str | None:
    """Best effort: "pid N (command)" of the process listening on TCP `port`."""
    inodes = set()
    for table in ("net/tcp", "net/tcp6"):
        try:
            lines = (proc / table).read_text().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            if len(f) > 9 and f[3] == "0A" and int(f[1].rsplit(":", 1)[1], 16) == port:
                inodes.add(f"socket:[{f[9]}]")
    if not inodes:
        return None
    for pid_dir in proc.glob("[0-9]*"):
        try:
            for fd in (pid_dir / "fd").iterdir():
                if os.readlink(fd) in inodes:
                    cmd = (pid_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                    return f"pid {pid_dir.name} ({cmd.strip()[:80]})"
        except OSError:
            continue
    return None


def check_router_port(
    endpoints: Sequence[str],
    bind: Callable[[str, int], str | None] = try_bind,
    holder: Callable[[int], str | None] = port_holder,
) -> Check:
    busy, free = [], []
    for ep in endpoints:
        proto, host, port = parse_endpoint(ep)
        if proto not in ("tcp", "tls"):
            free.append(f"{ep} (not checked)")
            continue
        err = bind(host, port)
        if err is None:
            free.append(ep)
        else:
            who = holder(port)
            busy.append(f"{ep}: {err}" + (f", held by {who}" if who else ""))
    if busy:
        return Check(
            "router-port",
            FAIL,
            "; ".join(busy),
            "stop the process holding it (a router still running?) or pick another: --port N",
        )
    return Check("router-port", OK, f"free: {', '.join(free)}")


# --- chromium -----------------------------------------------------------------------------------
def check_chromium(
    path: str = CHROMIUM,
    exists: Callable[[str], bool] = lambda p: os.access(p, os.X_OK),
    run: Callable[[list[str]], subprocess.CompletedProcess] | None = None,
) -> Check:
    fix = "sudo apt-get install chromium (or make browser-deps as root)"
    if not exists(path):
        return Check("chromium", WARN, f"{path} not found: the pages need a browser", fix)
    runner = run or (
        lambda cmd: subprocess.run(cmd, capture_output=True, text=True, timeout=30, check=False)
    )
    try:
        r = runner([path, "--version"])
    except (OSError, subprocess.TimeoutExpired) as exc:
        return Check("chromium", FAIL, f"{path} --version did not run: {exc}", fix)
    if r.returncode != 0:
        return Check(
            "chromium",
            FAIL,
            f"{path} --version exited {r.returncode}: {ic.short(r.stderr or r.stdout)}",
            "reinstall it: sudo apt-get install --reinstall chromium",
        )
    return Check("chromium", OK, (r.stdout or "").strip() or path)


# --- workload model ------------------------------------------------------------------------------
def workload_model_path() -> Path:
    from services.workload.models import default_model_path

    return default_model_path()


def load_workload_model(path: Path) -> Any:
    """As the live estimator loads it (services/workload/models.py load_default_bundle)."""
    from services.workload.models import ModelBundle
    from services.workload.params import feature_hash, load_workload_params
    from world.screen import load_layout

    h = feature_hash(load_workload_params().features, load_layout().model_dump())
    return ModelBundle.load(path, expected_hash=h)


def check_workload_model(
    path: Path | None = None, load: Callable[[Path], Any] = load_workload_model
) -> Check:
    p = path or workload_model_path()
    fix = "masc workload train --simulated (or train on the lab's sessions: --sessions FILE)"
    shown = _rel(p)
    if not p.exists():
        return Check(
            "workload-model", WARN, f"{shown} absent: the live estimator cannot start", fix
        )
    try:
        load(p)
    except Exception as exc:
        return Check("workload-model", WARN, f"{shown} not usable: {ic.short(exc)}", fix)
    return Check("workload-model", OK, f"{shown} loads")


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(REPO))
    except ValueError:
        return str(p)


# --- disk -----------------------------------------------------------------------------------
def check_disk(
    data_dir: Path,
    usage: Callable[[str], Any] = shutil.disk_usage,
    warn_gib: float = 5.0,
    fail_gib: float = 1.0,
) -> Check:
    d = Path(data_dir).resolve()
    probe = d
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = usage(str(probe)).free / GIB
    detail = f"{free:.1f} GiB free for logs in {data_dir}"
    fix = f"free space on that file system or write elsewhere (--data DIR; warn < {warn_gib:g} GiB)"
    if free < fail_gib:
        return Check("disk", FAIL, detail, fix)
    if free < warn_gib:
        return Check("disk", WARN, detail, fix)
    return Check("disk", OK, detail)


# --- clock --------------------------------------------------------------------------------------
#: a probe returns (synchronised True/False, how it knows) or None when it cannot tell
ClockProbe = Callable[[], tuple[bool, str] | None]


def _run_text(cmd: list[str], timeout: float = 5.0) -> str | None:
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout if r.returncode == 0 else None


def clock_timedatectl(run: Callable[[list[str]], str | None] = _run_text):
    out = run(["timedatectl", "show", "-p", "NTPSynchronized", "--value"])
    if out is None or out.strip() not in ("yes", "no"):
        return None
    return out.strip() == "yes", f"timedatectl NTPSynchronized={out.strip()}"


def clock_chronyc(run: Callable[[list[str]], str | None] = _run_text):
    out = run(["chronyc", "tracking"])
    if out is None:
        return None
    for ln in out.splitlines():
        if ln.lower().startswith("leap status"):
            status = ln.split(":", 1)[1].strip()
            return status.lower() != "not synchronised", f"chronyc leap status {status}"
    return None


class _Timeval(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_usec", ctypes.c_long)]


class _Timex(ctypes.Structure):  # struct timex of <sys/timex.h> (Linux, glibc)
    _fields_ = [
        ("modes", ctypes.c_uint),
        ("offset", ctypes.c_long),
        ("freq", ctypes.c_long),
        ("maxerror", ctypes.c_long),
        ("esterror", ctypes.c_long),
        ("status", ctypes.c_int),
        ("constant", ctypes.c_long),
        ("precision", ctypes.c_long),
        ("tolerance", ctypes.c_long),
        ("time", _Timeval),
        ("tick", ctypes.c_long),
        ("ppsfreq", ctypes.c_long),
        ("jitter", ctypes.c_long),
        ("shift", ctypes.c_int),
        ("stabil", ctypes.c_long),
        ("jitcnt", ctypes.c_long),
        ("calcnt", ctypes.c_long),
        ("errcnt", ctypes.c_long),
        ("stbcnt", ctypes.c_long),
        ("tai", ctypes.c_int),
        ("_reserved", ctypes.c_int * 11),
    ]


STA_UNSYNC = 0x0040
TIME_ERROR = 5


def clock_adjtimex():
    """The kernel's view (read only, modes 0): TIME_ERROR or STA_UNSYNC = not synchronised."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        tx = _Timex()
        state = libc.adjtimex(ctypes.byref(tx))
    except (OSError, AttributeError):
        return None
    if state < 0:
        return None
    unsync = state == TIME_ERROR or bool(tx.status & STA_UNSYNC)
    return (
        not unsync,
        f"kernel adjtimex state {state}, STA_UNSYNC {'set' if tx.status & STA_UNSYNC else 'clear'}"
        f", max error {tx.maxerror / 1e6:.3f} s",
    )


def check_clock(probes: Sequence[ClockProbe] = (clock_timedatectl, clock_chronyc, clock_adjtimex)):
    fix = "run an NTP client (chrony or systemd-timesyncd) on every host of the session"
    for probe in probes:
        got = probe()
        if got is None:
            continue
        synced, how = got
        if synced:
            return Check("clock", OK, f"NTP-synchronised ({how})")
        return Check("clock", WARN, f"not NTP-synchronised ({how})", fix)
    return Check(
        "clock", WARN, "NTP synchronisation unknown (no timedatectl, chronyc, adjtimex)", fix
    )


# --- G29 ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InputInfo:
    path: str  # /dev/input/eventN
    name: str
    vendor: int
    product: int


def list_input_devices(sys_root: Path = Path("/sys/class/input")) -> list[InputInfo]:
    """Event devices from sysfs (readable without access to the device nodes)."""
    out = []
    for ev in sorted(sys_root.glob("event*")):
        dev = ev / "device"
        try:
            name = (dev / "name").read_text().strip()
            vendor = int((dev / "id" / "vendor").read_text(), 16)
            product = int((dev / "id" / "product").read_text(), 16)
        except (OSError, ValueError):
            continue
        out.append(InputInfo(f"/dev/input/{ev.name}", name, vendor, product))
    return out


def open_input(path: str) -> Any:
    from evdev import InputDevice

    return InputDevice(path)


def check_g29(
    params: Any,
    devices: Callable[[], list[InputInfo]] = list_input_devices,
    access: Callable[[str], bool] = lambda p: os.access(p, os.R_OK | os.W_OK),
    open_device: Callable[[str], Any] = open_input,
) -> Check:
    """params: G29Params (config/wheel_gateway.yaml `g29`)."""
    want = f"{params.vendor_id:04x}:{params.product_id:04x}"
    hint = "docs/wheel_gateway.md (udev rule, hid-logitech)"
    if params.device_path:
        found = [InputInfo(params.device_path, params.device_path, -1, -1)]
        if not os.path.exists(params.device_path):
            return Check("g29", FAIL, f"{params.device_path} does not exist", f"plug it in; {hint}")
    else:
        found = [
            d
            for d in devices()
            if (d.vendor, d.product) == (params.vendor_id, params.product_id)
            or "g29" in d.name.lower()
        ]
    if not found:
        return Check(
            "g29",
            FAIL,
            f"no input device {want} (Logitech G29)",
            f"plug the wheel in with its switch on PS3 and check dmesg; {hint}",
        )
    problems = []
    for d in found:
        if not access(d.path):
            problems.append(f"{d.path} ({d.name}) not readable and writable by this user")
            continue
        try:
            dev = open_device(d.path)
        except Exception as exc:
            problems.append(f"{d.path}: cannot open: {ic.short(exc)}")
            continue
        try:
            caps = dev.capabilities()
        finally:
            with contextlib.suppress(Exception):
                dev.close()
        ff = caps.get(EV_FF, [])
        if FF_CONSTANT in ff:
            return Check("g29", OK, f"{d.path} ({d.name}, {want}): read-write, FF_CONSTANT")
        problems.append(f"{d.path} ({d.name}) has no force feedback FF_CONSTANT (EV_FF {ff})")
    perms = any("not readable" in p for p in problems)
    fix = (
        f"add the udev rule and the user to its group, then re-plug; {hint}"
        if perms
        else f"load the hid-logitech driver (lg4ff) for force feedback; {hint}"
    )
    return Check("g29", FAIL, "; ".join(problems), fix)


# --- CAN torque sensor --------------------------------------------------------------------------
def can_link(channel: str, run: Callable[[list[str]], str | None] = _run_text) -> dict | None:
    """``ip -details -json link show CHANNEL``: {"state", "bitrate"} or None when absent."""
    out = run(["ip", "-details", "-json", "link", "show", channel])
    if out is None:
        return None
    try:
        link = json.loads(out)[0]
    except (ValueError, IndexError, KeyError):
        return None
    info = (link.get("linkinfo") or {}).get("info_data") or {}
    return {
        "state": link.get("operstate", "UNKNOWN"),
        "flags": link.get("flags", []),
        "bitrate": (info.get("bittiming") or {}).get("bitrate"),
        "kind": (link.get("linkinfo") or {}).get("info_kind"),
    }


def check_can(
    params: Any,
    link: Callable[[str], dict | None] = can_link,
    open_bus: Callable[[Any], Any] | None = None,
    timeout_s: float = 1.0,
    frames_wanted: int = 100,
    clock: Callable[[], float] = time.monotonic,
) -> Check:
    """params: CanSensorParams (config/wheel_gateway.yaml `can`). Listens for the torque
    sensor's frames through the gateway's own receiver (CanTorqueSensor: id, checksum, counter)."""
    from services.wheel_gateway.backends import CanTorqueSensor

    ch, rate = params.channel, params.bitrate_bps
    up_fix = f"sudo ip link set {ch} up type can bitrate {rate}"
    notes = []
    if params.interface == "socketcan":
        li = link(ch)
        if li is None:
            return Check("can", FAIL, f"no CAN interface {ch}", f"plug the adapter in; {up_fix}")
        if "UP" not in li["flags"] and li["state"] != "UP":
            return Check("can", FAIL, f"{ch} is down ({li['state']})", up_fix)
        if li["bitrate"] is not None and int(li["bitrate"]) != rate:
            notes.append(f"bitrate {li['bitrate']} != configured {rate}")
    try:
        sensor = CanTorqueSensor(params, bus=open_bus(params) if open_bus else None)
    except Exception as exc:
        return Check("can", FAIL, f"cannot open {params.interface}:{ch}: {ic.short(exc)}", up_fix)
    first: tuple[float, int] | None = None  # (time, accepted count) at the first and last poll
    last: tuple[float, int] | None = None  # that brought frames
    try:
        t0 = clock()
        while clock() - t0 < timeout_s and sensor.stats["accepted"] < frames_wanted:
            before = sensor.stats["accepted"]
            now = clock()
            sensor.poll(now)
            n = sensor.stats["accepted"]
            if n > before:
                first = first or (now, n)
                last = (now, n)
            time.sleep(0.002)
    finally:
        sensor.close()
        if open_bus is not None:
            with contextlib.suppress(Exception):
                sensor.bus.shutdown()
    rejected = {k: v for k, v in sensor.stats.items() if k != "accepted" and v}
    rej = f"; rejected {rejected}" if rejected else ""
    frame = f"torque frames (id 0x{params.arbitration_id:X})"
    if first is None or last is None:
        why = "; ".join([*notes, f"none accepted within {timeout_s:g} s{rej}"])
        return Check(
            "can",
            FAIL,
            f"{ch}: no {frame}: {why}",
            f"check the sensor node's power, the 120 ohm terminations and the bitrate ({rate})",
        )
    n = sensor.stats["accepted"]
    hz = (last[1] - first[1]) / (last[0] - first[0]) if last[0] > first[0] else 0.0
    detail = f"{ch}: {n} {frame} accepted" + (f", ~{hz:.0f} Hz" if hz else "") + rej
    if notes or (hz and hz < params.expected_rate_hz / 2):
        slow = [] if not hz or hz >= params.expected_rate_hz / 2 else [f"rate {hz:.0f} Hz"]
        return Check(
            "can",
            WARN,
            "; ".join([detail, *notes, *slow]),
            f"expected {params.expected_rate_hz:g} Hz at {rate} bit/s: {up_fix}",
        )
    return Check("can", OK, detail)


# --- eye trackers ---------------------------------------------------------------------------
def check_eye_trackers(
    kinds: Iterable[str], importer: Callable[[str], Any] = importlib.import_module
) -> Check:
    missing, ok = [], []
    for kind in sorted(set(kinds)):
        module, package = EYE_TRACKER_SDKS[kind]
        try:
            importer(module)
        except Exception as exc:
            missing.append((kind, module, package, ic.short(exc)))
        else:
            ok.append(f"{kind} ({module})")
    if missing:
        detail = "; ".join(f"{k}: {m} does not import ({e})" for k, m, _, e in missing)
        pkgs = " ".join(p for _, _, p, _ in missing)
        note = " (the Tobii Pro SDK has wheels for CPython 3.10 only)" if "tobii" in detail else ""
        return Check("eye-trackers", WARN, detail, f"uv pip install {pkgs}{note}")
    return Check("eye-trackers", OK, "SDK imports: " + ", ".join(ok))


# --- the profile ----------------------------------------------------------------------------
@dataclass
class Needs:
    g29: bool = False
    can: bool = False
    eye_trackers: set[str] = field(default_factory=set)
    endpoints: list[str] = field(default_factory=list)


def _flag_values(args: Sequence[str], flag: str) -> list[str]:
    out = []
    for i, a in enumerate(args):
        if a == flag and i + 1 < len(args):
            out.append(args[i + 1])
        elif a.startswith(flag + "="):
            out.append(a.split("=", 1)[1])
    return out


def profile_needs(profile: Any) -> Needs:
    """What a profile's processes ask for (masc.runtime.processes.Profile: the flags it gives
    processes of the table)."""
    n = Needs(endpoints=list(profile.router.listen) if profile.router else [DEFAULT_ENDPOINT])
    for spec in profile.processes.values():
        for backend in _flag_values(spec.args, "--wheel-backend"):
            n.g29 |= backend in ("g29", "hardware")
            n.can |= backend == "hardware"
        for kind in _flag_values(spec.args, "--eye-tracker"):
            if kind in EYE_TRACKER_SDKS:
                n.eye_trackers.add(kind)
    return n


# --- running ----------------------------------------------------------------------------------
def run_checks(a: argparse.Namespace, emit: Callable[[Check], None] = lambda c: None):
    from masc.runtime.launcher import load_profile, with_port

    needs = Needs(endpoints=[DEFAULT_ENDPOINT])
    if a.profile:
        needs = profile_needs(load_profile(a.profile))
    endpoints = [with_port(e, a.port) for e in needs.endpoints]
    checks: list[Check] = []
    skipped: list[str] = []

    def add(c: Check) -> None:
        checks.append(c)
        emit(c)

    add(check_casadi_files())
    add(check_ipopt())
    add(check_acados(required=acados_required()))
    add(check_router_port(endpoints))
    add(check_chromium())
    add(check_workload_model())
    add(check_disk(Path(a.data)))
    add(check_clock())
    why = f"profile {a.profile} does not use it" if a.profile else "no --profile"
    if needs.g29 or needs.can:
        from masc.runtime.config import load_params
        from services.wheel_gateway.params import WheelGatewayParams

        wp = load_params("wheel_gateway", WheelGatewayParams)
        if needs.g29:
            add(check_g29(wp.g29))
        if needs.can:
            add(check_can(wp.can, timeout_s=a.can_timeout))
        else:
            skipped.append(f"can ({why})")
    else:
        skipped += [f"g29 ({why})", f"can ({why})"]
    if needs.eye_trackers:
        add(check_eye_trackers(needs.eye_trackers))
    else:
        skipped.append(f"eye-trackers ({why})")
    return checks, skipped


def format_check(c: Check) -> str:
    line = f"{c.status:<5}{c.name:<16}{c.detail}"
    return line + (f"\n{'':<21}fix: {c.fix}" if c.status != OK and c.fix else "")


@contextlib.contextmanager
def _stdout_to_stderr(active: bool):
    """With --json, whatever a check's library prints (Python or C) goes to stderr, so that
    stdout carries the one JSON object only."""
    if not active:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc doctor", description=__doc__.split("\n")[0])
    ap.add_argument("--profile", help="deploy/profiles/NAME.yaml: also check its hardware")
    ap.add_argument("--port", type=int, default=None, help="router port (default the profile's)")
    ap.add_argument("--data", default="runs", help="output folder of the logs (default runs/)")
    ap.add_argument("--can-timeout", type=float, default=1.0, help="seconds to wait for frames")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    human = sys.stderr if a.json else sys.stdout
    try:
        with _stdout_to_stderr(a.json):
            checks, skipped = run_checks(a, emit=lambda c: print(format_check(c), file=human))
    except FileNotFoundError as exc:  # an unknown profile
        print(f"masc doctor: {exc}", file=sys.stderr)
        return 2
    counts = {s: sum(c.status == s for c in checks) for s in (OK, WARN, FAIL)}
    if skipped:
        print(f"skipped: {', '.join(skipped)}", file=human)
    verdict = FAIL if counts[FAIL] else WARN if counts[WARN] else OK
    print(
        f"{verdict}: {counts[OK]} ok, {counts[WARN]} warnings, {counts[FAIL]} failures", file=human
    )
    if a.json:
        out = {
            "status": verdict,
            "ok": not counts[FAIL],
            "counts": counts,
            "checks": [asdict(c) for c in checks],
            "skipped": skipped,
            "profile": a.profile,
        }
        print(json.dumps(out))
    return 1 if counts[FAIL] else 0


if __name__ == "__main__":
    sys.exit(main())
