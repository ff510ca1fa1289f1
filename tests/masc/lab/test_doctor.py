"""`masc doctor` (masc/lab/doctor.py): each check with its failure faked through its probes, and the
command line (one JSON object, non-zero exit status on FAIL)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from types import SimpleNamespace

import can
import pytest
from casadi_scratch import REPO, build_scratch, scratch_env

from masc.lab import doctor as dr
from masc.runtime.config import load_params
from services.autonomy import selfcheck as ic
from services.wheel_gateway.can_frame import encode_torque_frame
from services.wheel_gateway.params import WheelGatewayParams

WP = load_params("wheel_gateway", WheelGatewayParams)


def one_line_fix(c: dr.Check) -> None:
    assert c.fix and "\n" not in c.fix, c


# --- backends and CasADi's files -----------------------------------------------------------------
def test_ipopt_ok_and_missing_plugin():
    good = ic.ProbeResult("ipopt", True, "IPOPT Solve_Succeeded")
    assert dr.check_ipopt(run=lambda name: good).status == dr.OK
    msg = ic.ipopt_broken_message("Plugin 'ipopt' is not found.", ["comma-deps-acados"])
    c = dr.check_ipopt(run=lambda name: ic.ProbeResult("ipopt", False, msg))
    assert c.status == dr.FAIL
    assert "Plugin 'ipopt' is not found" in c.detail and "comma-deps-acados" in c.detail
    assert c.fix == ic.casadi_fix() and "make repair" in c.fix
    one_line_fix(c)


def test_ipopt_missing_plugin_for_real(acados_overwritten):
    """The real probe in a child process over the scratch copy with acados' files."""
    env = scratch_env(acados_overwritten)
    c = dr.check_ipopt(run=lambda name: ic.run_probe(name, env=env))
    assert c.status == dr.FAIL and "Plugin 'ipopt' is not found" in c.detail
    assert c.fix == ic.casadi_fix()


def test_acados_missing_is_a_warning_unless_selected():
    missing = ic.ProbeResult("acados", False, "not installed", state="missing")
    c = dr.check_acados(run=lambda name: missing)
    assert c.status == dr.WARN and "comma-deps-acados" in c.fix
    assert dr.check_acados(run=lambda name: missing, required=True).status == dr.FAIL
    broken = ic.ProbeResult("acados", False, ic.acados_broken_message("load: libhpipm.so: no"))
    c = dr.check_acados(run=lambda name: broken)
    assert c.status == dr.FAIL and "libhpipm.so" in c.detail and c.fix == ic.acados_fix()


def test_casadi_files_tampered(tmp_path):
    site = build_scratch(tmp_path / "s", {"casadi/_casadi.so": b"not a library"})
    c = dr.check_casadi_files(verify=lambda: ic.verify_record(path=[str(site)]))
    assert c.status == dr.FAIL and "casadi/_casadi.so" in c.detail
    assert c.fix == ic.casadi_fix()
    c = dr.check_casadi_files(verify=lambda: ic.RecordReport("casadi", error="casadi gone"))
    assert c.status == dr.FAIL and c.detail == "casadi gone"
    assert dr.check_casadi_files().status == dr.OK  # this environment


# --- router port -------------------------------------------------------------------------------
def test_router_port_taken_by_a_real_listener():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        c = dr.check_router_port([f"tcp/127.0.0.1:{port}"])
        assert c.status == dr.FAIL
        assert f"pid {os.getpid()}" in c.detail  # this test holds it
        one_line_fix(c)
    assert dr.check_router_port([f"tcp/127.0.0.1:{port}"]).status == dr.OK


def test_endpoint_parsing():
    assert dr.parse_endpoint("tcp/127.0.0.1:7447") == ("tcp", "127.0.0.1", 7447)
    assert dr.parse_endpoint("tcp/[::1]:7448") == ("tcp", "::1", 7448)


# --- chromium ---------------------------------------------------------------------------------
def _script(tmp_path: Path, body: str) -> str:
    p = tmp_path / "chromium"
    p.write_text(f"#!/bin/sh\n{body}\n")
    p.chmod(0o755)
    return str(p)


def test_chromium_absent_broken_and_present(tmp_path):
    c = dr.check_chromium(str(tmp_path / "none"))
    assert c.status == dr.WARN and "apt-get install chromium" in c.fix
    c = dr.check_chromium(_script(tmp_path, "echo 'missing libnss3.so' >&2; exit 127"))
    assert c.status == dr.FAIL and "libnss3" in c.detail
    one_line_fix(c)
    c = dr.check_chromium(_script(tmp_path, "echo 'Chromium 120.0 built on Debian'"))
    assert c.status == dr.OK and c.detail.startswith("Chromium 120")


# --- workload model -------------------------------------------------------------------------------
def test_workload_model_absent_unusable_and_ok(tmp_path):
    p = tmp_path / "model.joblib"
    c = dr.check_workload_model(p)
    assert c.status == dr.WARN and c.fix.startswith("masc workload train --simulated")
    p.write_bytes(b"garbage")
    c = dr.check_workload_model(p)  # the real loader
    assert c.status == dr.WARN and "not usable" in c.detail
    assert dr.check_workload_model(p, load=lambda path: object()).status == dr.OK


def test_workload_model_path_is_the_estimators():
    assert dr.workload_model_path() == REPO / "var" / "workload" / "model.joblib"


# --- disk -------------------------------------------------------------------------------------
@pytest.mark.parametrize(("gib", "status"), [(0.5, "FAIL"), (3.0, "WARN"), (50.0, "OK")])
def test_disk_thresholds(tmp_path, gib, status):
    seen = []

    def usage(path):
        seen.append(path)
        return SimpleNamespace(free=gib * dr.GIB)

    c = dr.check_disk(tmp_path / "runs" / "not-yet", usage=usage)
    assert c.status == status
    assert seen == [str(tmp_path)]  # the nearest existing folder
    if status != "OK":
        one_line_fix(c)


# --- clock ------------------------------------------------------------------------------------
def test_clock_unknown_unsynchronised_and_synchronised():
    c = dr.check_clock([lambda: None, lambda: None])
    assert c.status == dr.WARN and "unknown" in c.detail
    one_line_fix(c)
    c = dr.check_clock([lambda: None, lambda: (False, "chronyc leap status Not synchronised")])
    assert c.status == dr.WARN and "not NTP-synchronised" in c.detail
    assert dr.check_clock([lambda: (True, "timedatectl")]).status == dr.OK


def test_clock_probe_parsers():
    got = dr.clock_timedatectl(run=lambda cmd: "yes\n")
    assert got == (True, "timedatectl NTPSynchronized=yes")
    assert dr.clock_timedatectl(run=lambda cmd: None) is None  # PID 1 is not systemd
    chrony = "Reference ID    : 00000000 ()\nLeap status     : Not synchronised\n"
    assert dr.clock_chronyc(run=lambda cmd: chrony)[0] is False
    assert dr.clock_chronyc(run=lambda cmd: "Leap status     : Normal\n")[0] is True
    got = dr.clock_adjtimex()  # the real kernel call answers on Linux
    assert got is not None and "adjtimex" in got[1]


# --- G29 -----------------------------------------------------------------------------------------
class FakeEvdev:
    """What check_g29 uses of evdev.InputDevice."""

    def __init__(self, ff: list[int]):
        self.ff = ff
        self.closed = False

    def capabilities(self):
        return {0x03: [0x00], dr.EV_FF: self.ff}

    def close(self):
        self.closed = True


G29 = dr.InputInfo("/dev/input/event7", "Logitech G29 Driving Force Racing Wheel", 0x046D, 0xC24F)
MOUSE = dr.InputInfo("/dev/input/event2", "USB Optical Mouse", 0x046D, 0xC077)


def test_g29_absent():
    c = dr.check_g29(WP.g29, devices=lambda: [MOUSE])
    assert c.status == dr.FAIL and "046d:c24f" in c.detail
    one_line_fix(c)


def test_g29_without_permissions():
    c = dr.check_g29(WP.g29, devices=lambda: [MOUSE, G29], access=lambda p: False)
    assert c.status == dr.FAIL and "not readable and writable" in c.detail and "udev" in c.fix


def test_g29_without_constant_force():
    dev = FakeEvdev(ff=[0x51])  # FF_PERIODIC only
    c = dr.check_g29(
        WP.g29, devices=lambda: [G29], access=lambda p: True, open_device=lambda p: dev
    )
    assert c.status == dr.FAIL and "FF_CONSTANT" in c.detail and dev.closed


def test_g29_ok():
    dev = FakeEvdev(ff=[dr.FF_CONSTANT, 0x60])
    opened = []

    def open_device(p):
        opened.append(p)
        return dev

    c = dr.check_g29(
        WP.g29, devices=lambda: [MOUSE, G29], access=lambda p: True, open_device=open_device
    )
    assert c.status == dr.OK and opened == [G29.path] and dev.closed


def test_input_devices_from_sysfs(tmp_path):
    rows = [("event3", "Logitech G29", "046d", "c24f"), ("event9", "kbd", "1", "2")]
    for ev, name, vid, pid in rows:
        d = tmp_path / ev / "device"
        (d / "id").mkdir(parents=True)
        (d / "name").write_text(name + "\n")
        (d / "id" / "vendor").write_text(vid + "\n")
        (d / "id" / "product").write_text(pid + "\n")
    found = dr.list_input_devices(tmp_path)
    assert dr.InputInfo("/dev/input/event3", "Logitech G29", 0x046D, 0xC24F) in found
    assert len(found) == 2


# --- CAN torque sensor (python-can's in-process virtual bus) -----------------------------------
def _virtual(ch: str):
    return WP.can.model_copy(update={"interface": "virtual", "channel": ch})


class Sender:
    """Sends torque frames on a virtual channel at ~rate_hz until stopped."""

    def __init__(self, ch: str, rate_hz: float = 500.0, corrupt: bool = False):
        self.ch, self.period, self.corrupt = ch, 1.0 / rate_hz, corrupt
        self.stop = threading.Event()
        self.th = threading.Thread(target=self.run, daemon=True)

    def run(self) -> None:
        bus = can.Bus(interface="virtual", channel=self.ch)
        k = 0
        try:
            while not self.stop.is_set():
                data = bytearray(encode_torque_frame(0.2, k % 256, WP.can.arbitration_id, 0.001))
                if self.corrupt:
                    data[3] ^= 0xFF
                bus.send(can.Message(arbitration_id=WP.can.arbitration_id, data=bytes(data),
                                     is_extended_id=False))  # fmt: skip
                k += 1
                time.sleep(self.period)
        finally:
            bus.shutdown()

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(5)


def test_can_no_frames():
    c = dr.check_can(_virtual(f"doctor-{uuid.uuid4().hex}"), timeout_s=0.3)
    assert c.status == dr.FAIL and "none accepted within 0.3 s" in c.detail
    one_line_fix(c)


def test_can_frames_arrive():
    ch = f"doctor-{uuid.uuid4().hex}"
    with Sender(ch):
        c = dr.check_can(_virtual(ch), timeout_s=3.0, frames_wanted=30)
    assert c.status in (dr.OK, dr.WARN), c  # WARN only if this loaded machine sends slowly
    assert "torque frames (id 0x2A0) accepted" in c.detail


def test_can_frames_with_bad_checksums_are_not_enough():
    ch = f"doctor-{uuid.uuid4().hex}"
    with Sender(ch, corrupt=True):
        c = dr.check_can(_virtual(ch), timeout_s=0.5)
    assert c.status == dr.FAIL and "'checksum'" in c.detail


def test_can_socketcan_interface_absent_down_and_wrong_bitrate():
    c = dr.check_can(WP.can, link=lambda ch: None)
    assert c.status == dr.FAIL and "no CAN interface can0" in c.detail
    assert "bitrate 500000" in c.fix
    down = {"state": "DOWN", "flags": ["NOARP"], "bitrate": None, "kind": "can"}
    c = dr.check_can(WP.can, link=lambda ch: down)
    assert c.status == dr.FAIL and "down" in c.detail and "ip link set can0 up" in c.fix
    # up at 250 kbit/s: the bus opened is a virtual one standing in for can0, with frames on it
    ch = f"doctor-{uuid.uuid4().hex}"
    up = {"state": "UP", "flags": ["UP"], "bitrate": 250000, "kind": "can"}
    with Sender(ch):
        c = dr.check_can(
            WP.can,
            link=lambda name: up,
            open_bus=lambda p: can.Bus(interface="virtual", channel=ch),
            timeout_s=3.0,
            frames_wanted=30,
        )
    assert c.status == dr.WARN and "bitrate 250000 != configured 500000" in c.detail


def test_can_link_parser():
    out = json.dumps(
        [{"operstate": "UP", "flags": ["NOARP", "UP", "LOWER_UP"],
          "linkinfo": {"info_kind": "can", "info_data": {"bittiming": {"bitrate": 500000}}}}]
    )  # fmt: skip
    li = dr.can_link("can0", run=lambda cmd: out)
    assert li == {"state": "UP", "flags": ["NOARP", "UP", "LOWER_UP"], "bitrate": 500000,
                  "kind": "can"}  # fmt: skip
    assert dr.can_link("can0", run=lambda cmd: None) is None


# --- eye trackers and the profile --------------------------------------------------------------
def test_eye_tracker_sdk_missing():
    def importer(name):
        if name == "tobii_research":
            raise ModuleNotFoundError("No module named 'tobii_research'")
        return object()

    c = dr.check_eye_trackers(["lsl", "tobii"], importer=importer)
    assert c.status == dr.WARN and "tobii_research" in c.detail and "tobii-research" in c.fix
    assert dr.check_eye_trackers(["lsl"], importer=lambda n: object()).status == dr.OK


def test_profile_needs():
    from masc.runtime.launcher import load_profile

    assert dr.profile_needs(load_profile("all-in-one")) == dr.Needs(
        endpoints=["tcp/127.0.0.1:7447"]
    )
    lab = dr.profile_needs(load_profile("lab-g29"))
    assert lab.g29 and lab.can and not lab.eye_trackers


def test_profile_with_an_eye_tracker(tmp_path):
    from masc.runtime.launcher import load_profile

    p = tmp_path / "eyes.yaml"
    p.write_text(
        "name: eyes\nprocesses:\n"
        "  wheel_gateway: {args: ['--wheel-backend', 'g29']}\n"
        "  workload: {args: ['--eye-tracker=pupil-labs']}\n"
    )
    n = dr.profile_needs(load_profile(str(p)))
    assert n.g29 and not n.can and n.eye_trackers == {"pupil-labs"}


# --- the command ---------------------------------------------------------------------------------
def test_main_exit_status_and_json(monkeypatch, capsys):
    checks = [dr.Check("a", dr.OK, "fine"), dr.Check("b", dr.WARN, "meh", "do x")]

    def run_checks(a, emit):
        for c in checks:
            emit(c)
        return checks, ["g29 (no --profile)"]

    monkeypatch.setattr(dr, "run_checks", run_checks)
    assert dr.main(["--json"]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert "WARN b" in " ".join(out.err.split())  # the human lines on stderr
    assert doc["status"] == "WARN" and doc["ok"] is True and doc["counts"]["WARN"] == 1
    checks.append(dr.Check("c", dr.FAIL, "broken", "fix it"))
    assert dr.main([]) == 1
    out = capsys.readouterr()
    assert "FAIL c" in " ".join(out.out.split()) and "fix: fix it" in out.out


def test_unknown_profile_is_an_error(capsys):
    assert dr.main(["--profile", "no-such-profile"]) == 2
    assert "no profile" in capsys.readouterr().err


def test_masc_doctor_json_is_one_object_and_fails_on_a_taken_port(tmp_path):
    """The real command (through the command table): every check runs; the router port is held."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run(
            [sys.executable, "-m", "masc.lab.cli", "doctor", "--json", "--port", str(port),
             "--data", str(tmp_path)],
            capture_output=True, text=True, cwd=str(REPO), timeout=600, check=False,
        )  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    doc = json.loads(r.stdout)  # exactly one JSON object: nothing else on stdout
    assert isinstance(doc, dict) and r.stdout.strip().count("\n") == 0
    by = {c["name"]: c for c in doc["checks"]}
    assert by["router-port"]["status"] == "FAIL" and str(port) in by["router-port"]["detail"]
    assert by["ipopt"]["status"] == "OK" and by["casadi-files"]["status"] == "OK"
    assert {"acados", "chromium", "workload-model", "disk", "clock"} <= set(by)
    assert doc["ok"] is False and doc["status"] == "FAIL"
    assert "FAIL router-port" in " ".join(r.stderr.split())  # the human lines went to stderr


def test_masc_doctor_on_acados_files_over_casadi(acados_overwritten, tmp_path):
    """The real command in the bad state of issue 12: both CasADi checks FAIL with the fix."""
    r = subprocess.run(
        [sys.executable, "-m", "masc.lab.doctor", "--json", "--port", "0", "--data", str(tmp_path)],
        capture_output=True, text=True, cwd=str(REPO), timeout=600, check=False,
        env=scratch_env(acados_overwritten),
    )  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    by = {c["name"]: c for c in json.loads(r.stdout)["checks"]}
    for name in ("casadi-files", "ipopt"):
        assert by[name]["status"] == "FAIL", by[name]
        assert "overwritten by comma-deps-acados" in by[name]["detail"]
        assert by[name]["fix"] == ic.casadi_fix()
    assert "Plugin 'ipopt' is not found" in by["ipopt"]["detail"]
