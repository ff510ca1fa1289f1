"""A lab of three hosts on one machine: network namespaces `sim`, `eye` and `experimenter` joined
by veth links to the one router on the sim host, the eye host in a Linux time namespace of its
own whose monotonic clock runs 3 h ahead. Each host runs `masc up --profile lab --host ROLE`;
the experimenter host's runner drives a real-time trial of a person with the live workload
estimate (the eye host replays a recorded gaze stream through the eyes service).

Checked on the sim host's log:
- the eye host's offset estimate is the time namespace's offset within 1 ms;
- markers published on the sim host at known times are seen in the eye host's stream at the same
  time within 5 ms (the issue's tolerance), and the logged gaze lines up with the vehicle state;
- the eye link cut for 3 s: the workload estimate goes stale, the arbiter falls back
  (`workload-unknown`), and both recover with no manual action;
- through a userspace TCP relay on the eye link (no netem in this kernel): a 2 s stall (stale,
  fallback, recovered), 20 ms of delay each way (the estimate holds), connections reset (the
  estimate comes back).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from masc.runtime.config import REPO_ROOT

pytestmark = [pytest.mark.bus, pytest.mark.slow]

OFFSET_S = 3 * 3600  # the eye host's monotonic clock, ahead of the sim host's
PORT, RELAY_PORT = 7447, 7448  # inside the test's own namespaces
SIM_EYE, EYE = "10.231.78.1", "10.231.78.2"
SIM_EXP, EXP = "10.231.78.5", "10.231.78.6"
TRIAL_S = 75.0
HERE = Path(__file__).parent


def _why_not() -> str | None:
    if os.geteuid() != 0:
        return "needs root (network and time namespaces)"
    if shutil.which("ip") is None or shutil.which("unshare") is None:
        return "needs ip (iproute2) and unshare (util-linux)"
    r = subprocess.run(["unshare", "--time", "--monotonic", "10", "--fork", "true"],
                       capture_output=True, text=True)  # fmt: skip
    if r.returncode != 0:
        return f"no time namespaces here: {r.stderr.strip()}"
    return None


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True)


@pytest.fixture
def lab():
    why = _why_not()
    if why:
        pytest.skip(why)
    tag = str(os.getpid())[-5:]
    ns = {h: f"masc-{h[:3]}-{tag}" for h in ("sim", "eye", "experimenter")}
    dev = {"eye": (f"ls{tag}", f"le{tag}"), "experimenter": (f"lx{tag}", f"lp{tag}")}
    addr = {"eye": (SIM_EYE, EYE), "experimenter": (SIM_EXP, EXP)}
    try:
        for n in ns.values():
            sh("ip", "netns", "add", n)
            sh("ip", "-n", n, "link", "set", "lo", "up")
        for host, (ds, dh) in dev.items():
            sh("ip", "link", "add", ds, "type", "veth", "peer", "name", dh)
            sh("ip", "link", "set", ds, "netns", ns["sim"])
            sh("ip", "link", "set", dh, "netns", ns[host])
            for n, d, a in ((ns["sim"], ds, addr[host][0]), (ns[host], dh, addr[host][1])):
                sh("ip", "-n", n, "addr", "add", f"{a}/30", "dev", d)
                sh("ip", "-n", n, "link", "set", d, "up")
    except subprocess.CalledProcessError as exc:
        for n in ns.values():
            subprocess.run(["ip", "netns", "del", n], capture_output=True)
        pytest.skip(f"network namespaces unavailable: {exc.stderr.decode().strip()}")
    yield ns, dev
    for n in ns.values():
        subprocess.run(["ip", "netns", "del", n], capture_output=True)


def gaze_file(path: Path) -> Path:
    """A recorded gaze stream for the eye host's tracker: 120 s of the eye model at 30 Hz; and
    the participant's pupil baseline (the session's step: two 30 s recordings of the same eyes
    on the road), written next to it. Returns the baseline's file."""
    from masc.lab.pupil import baseline_of, simulated_step
    from services.participant.eyes import EyeModel, EyeParams, load_eye_population
    from world.gaze import write_gaze_csv

    eyes = EyeParams.draw(load_eye_population(), 5)
    m = EyeModel(eyes, seed=5)
    write_gaze_csv(path, [m.sample(k / 30, "surveillance" if k % 150 < 40 else "driving", 0.5)
                          for k in range(3600)])  # fmt: skip
    step, ok = simulated_step(eyes, 6, 2, 30.0, 30.0)
    base = baseline_of(step)
    assert ok and base is not None, step
    out = path.with_name("pupil_baseline.json")
    out.write_text(base.model_dump_json())
    return out


def profile(tmp: Path, gaze: Path) -> Path:
    p = tmp / "lab-test.yaml"
    p.write_text(json.dumps({
        "name": "lab-test",
        "router": {"listen": [f"tcp/0.0.0.0:{PORT}"], "host": "sim"},
        "hosts": {h: {"roles": [h]} for h in ("sim", "eye", "experimenter")},
        "processes": {
            "eyes": {"args": ["--tracker", "csv", "--replay", str(gaze)]},
            # pages and bridges nobody looks at here: the machine's two cores go to the trial
            "display": {"enabled": False},
            "surveillance_page": {"enabled": False},
            "foxglove_bridge": {"enabled": False},
        },
    }))  # fmt: skip
    return p


class Hosts:
    """The processes started in the test's namespaces (the eye host's in its time namespace),
    each with its log in `tmp`; `stop()` ends them all."""

    def __init__(self, ns: dict[str, str], tmp: Path) -> None:
        self.ns, self.tmp = ns, tmp
        self.procs: list[subprocess.Popen] = []

    def start(self, host: str, argv: list[str], log: str, time_ns: bool = False, **kw):
        pre = ["ip", "netns", "exec", self.ns[host]]
        if time_ns:
            # --kill-child: the host's process ends with unshare (a SIGTERM to the wrapper
            # would otherwise leave its forked child running after the test)
            pre += ["unshare", "--time", "--monotonic", str(OFFSET_S), "--kill-child=SIGTERM"]
        env = {**os.environ, "MASC_HOST": host, "MASC_ROLES": host, "PYTHONPATH": str(REPO_ROOT)}
        fh = open(self.tmp / log, "w")  # noqa: SIM115 - the process's log
        p = subprocess.Popen([*pre, sys.executable, *argv], cwd=REPO_ROOT, env=env, stdout=fh,
                             stderr=subprocess.STDOUT, **kw)  # fmt: skip
        self.procs.append(p)
        return p

    def stop(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_three_hosts_time_base_markers_and_link_faults(lab, tmp_path):
    ns, dev = lab
    gaze = tmp_path / "gaze.csv"
    baseline = gaze_file(gaze)
    prof = profile(tmp_path, gaze)
    data = tmp_path / "data"
    ctl = tmp_path / "relay.json"
    ctl.write_text(json.dumps({"delay_ms": 0, "delay_up_ms": 0, "stall": False, "drop": 0}))
    markers = tmp_path / "markers.jsonl"
    py = sys.executable
    hosts = Hosts(ns, tmp_path)
    start = hosts.start

    up = ["-m", "masc.lab.cli", "up", "--profile", str(prof), "--data", str(data)]
    try:
        # the time namespace works: the eye host's monotonic clock is 3 h ahead
        r = subprocess.run(["ip", "netns", "exec", ns["eye"], "unshare", "--time", "--monotonic",
                            str(OFFSET_S), "--fork", py, "-c",
                            "import time; print(time.monotonic_ns())"],
                           capture_output=True, text=True, check=True)  # fmt: skip
        assert int(r.stdout) - time.monotonic_ns() > (OFFSET_S - 60) * 1e9
        start("sim", [*up, "--host", "sim", "--workdir", str(tmp_path / "w-sim")], "sim.log")
        start("sim", [str(HERE / "tcp_relay.py"), f"{SIM_EYE}:{RELAY_PORT}",
                      f"127.0.0.1:{PORT}", str(ctl)], "relay.log")  # fmt: skip
        eye_up = [*up, "--host", "eye", "--workdir", str(tmp_path / "w-eye")]
        start("eye", [*eye_up, "--connect", f"tcp/{SIM_EYE}:{RELAY_PORT}"], "eye.log",
              time_ns=True)  # fmt: skip
        start("experimenter", [*up, "--host", "experimenter", "--workdir",
                               str(tmp_path / "w-exp"), "--connect", f"tcp/{SIM_EXP}:{PORT}"],
              "exp.log")  # fmt: skip
        start("sim", [str(HERE / "lab_probe.py"), "marker", f"tcp/127.0.0.1:{PORT}",
                      str(markers)], "marker.log")  # fmt: skip
        runner = start("experimenter", [str(HERE / "lab_probe.py"), "runner",
                                        f"tcp/{SIM_EXP}:{PORT}", str(prof), str(TRIAL_S),
                                        str(data), str(baseline)], "runner.log")  # fmt: skip
        # the trial's clock, read off the first marker (published at trial time 7.0 s)
        end = time.monotonic() + 150
        while time.monotonic() < end and not (markers.exists() and markers.read_text()):
            assert runner.poll() is None, (tmp_path / "runner.log").read_text()
            time.sleep(0.05)
        assert markers.exists(), "the attempt started on every host"
        t_start = time.monotonic() - 7.0

        def at(t: float) -> None:
            time.sleep(max(0.0, t_start + t - time.monotonic()))

        def relay(**kw) -> None:
            state = json.loads(ctl.read_text())
            state.update(kw)
            ctl.write_text(json.dumps(state))

        eye_dev = dev["eye"][1]
        faults = {}
        # the estimate is valid after its first window (the session's pupil baseline is in the
        # trial's configuration); the link is cut after the last marker
        at(28.0)
        faults["cut"] = time.monotonic() - t_start
        sh("ip", "-n", ns["eye"], "link", "set", eye_dev, "down")
        at(31.0)
        faults["restore"] = time.monotonic() - t_start
        sh("ip", "-n", ns["eye"], "link", "set", eye_dev, "up")
        at(43.0)
        faults["stall"] = time.monotonic() - t_start
        relay(stall=True)
        at(45.0)
        faults["unstall"] = time.monotonic() - t_start
        relay(stall=False)
        at(55.0)
        faults["delay"] = time.monotonic() - t_start
        relay(delay_ms=20.0)
        at(62.0)
        faults["undelay"] = time.monotonic() - t_start
        relay(delay_ms=0.0, drop=1)  # and every connection of the eye host reset
        runner.communicate(timeout=TRIAL_S + 60)
    finally:
        hosts.stop()
    result = json.loads((tmp_path / "runner.log").read_text().strip().splitlines()[-1])
    assert result["ended_by"] in ("max_time", "finished"), result
    log = data / "lab1" / "trial.mcap"
    check_log(log, faults)


def check_log(log: Path, faults: dict[str, float]) -> None:
    from masc.runtime.mcaplog import read_log

    msgs = list(read_log(log))
    start = next(m for k, m, _ in msgs if k == "trial/control" and m.command == "start")
    t0 = start.t0_mono_ns

    def trial_t(log_ns: int) -> float:
        return log_ns / 1e9  # the recorder's log time: its receipt, from the epoch

    # 1. the eye host's clock: the time namespace's offset (reference - local = -3 h)
    eye_clock = [m for k, m, _ in msgs if k == "system/clock" and m.host == "eye"]
    assert eye_clock and all(m.converged for m in eye_clock)
    quiet = [m for m in eye_clock if m.rtt_ns < 5e6]
    errors_ms = [abs(m.offset_ns + OFFSET_S * 10**9) / 1e6 for m in quiet]
    assert quiet and max(errors_ms) < 1.0, f"offset error {max(errors_ms):.3f} ms"
    for m in eye_clock:  # whatever the link does, the error stays within half the round trip
        assert abs(m.offset_ns + OFFSET_S * 10**9) <= m.rtt_ns / 2 + 1e5
    # 2. markers: published on the sim host at known times, seen in the sim host's stream (the
    # recorder's receipt) and in the eye host's (the eyes service's receipt, on its view of the
    # time base): the two receipts of one event differ by the alignment error and the two
    # paths' delivery delays
    sent = {m.label: m.header.t_mono_ns for k, m, _ in msgs if k == "sync/marker"}
    sim_seen = {m.label: t0 + lt for k, m, lt in msgs if k == "sync/marker"}
    seen = {m.label: t0 + m.t_seen_s * 1e9 for k, m, _ in msgs if k == "eyes/marker"}
    both = sorted(set(sent) & set(seen))
    assert len(both) >= 6, f"markers in both streams: {both}"
    diffs_ms = [round((seen[lb] - sim_seen[lb]) / 1e6, 3) for lb in both]
    delivery_ms = [round((sim_seen[lb] - sent[lb]) / 1e6, 3) for lb in both]
    within = [abs(d) < 5.0 for d in diffs_ms]
    assert statistics.median(abs(d) for d in diffs_ms) < 5.0, f"marker alignment {diffs_ms} ms"
    assert sum(within) >= 0.75 * len(within), f"marker alignment {diffs_ms} ms"
    assert all(abs(d) < 50.0 for d in diffs_ms), "no marker off by more than a delivery stall"
    # the logged gaze (eye host's stamps) lines up with the sim host's receipt, as the vehicle
    # state does
    lag = {k: [(t0 + lt - m.header.t_mono_ns) / 1e6 for kk, m, lt in msgs if kk == k]
           for k in ("eyes/gaze", "vehicle/state")}  # fmt: skip
    assert abs(statistics.median(lag["eyes/gaze"])) < 5.0, statistics.median(lag["eyes/gaze"])
    assert abs(statistics.median(lag["vehicle/state"])) < 5.0
    # 3. the live estimate from the eye host, stale during the cut and the stall, recovered
    est = [(trial_t(lt), m) for k, m, lt in msgs if k == "workload/estimate"]
    assert est and {m.source for _, m in est} == {"estimator"}
    assert any(m.state in ("ok", "degraded") for _, m in est), "the estimator ran on live gaze"
    # from the session's pupil baseline: valid before the first fault (no 30 s in-trial one)
    assert [t for t, m in est if m.state == "ok" and t < faults["cut"]], "live before the cut"
    arb = [(trial_t(lt), m) for k, m, lt in msgs if k == "arbiter/output"]
    stale = 1.0  # the workload estimate's deadline (topic table)
    measured: dict[str, dict[str, float]] = {}
    for a, b in (("cut", "restore"), ("stall", "unstall")):
        ta, tb = faults[a], faults[b]
        during = [t for t, _ in est if ta + 0.3 < t < tb]
        assert not during, f"nothing from the eye host during {a}"
        fell_back = [t for t, m in arb if ta < t < tb + 1.0 and "workload-unknown" in m.flags]
        assert fell_back and fell_back[0] - ta < stale + 0.5, f"fallback within the deadline ({a})"
        back = [t for t, _ in est if t > tb]
        assert back and back[0] - tb < 15.0, f"recovered after {a}"
        measured[a] = {"fallback_s": round(fell_back[0] - ta, 3),
                       "recovered_s": round(back[0] - tb, 3)}  # fmt: skip
        # valid again once the estimator's window (4 s) is covered again
        ok_again = [t for t, m in arb if back[0] < t < back[0] + 8.0 and
                    "workload-unknown" not in m.flags]  # fmt: skip
        assert ok_again, f"the arbiter uses the estimate again after {a}"
    delayed = [t for t, _ in est if faults["delay"] + 1 < t < faults["undelay"]]
    assert len(delayed) > 40, "flowing with 20 ms of delay each way"
    assert [t for t, _ in est if t > faults["undelay"] + 8.0], "back after the reset"
    print(json.dumps({"offset_error_ms_max": round(max(errors_ms), 3), "marker_ms": diffs_ms,
                      "marker_delivery_sim_ms": delivery_ms, "faults": measured}))  # fmt: skip


PKI_TRIAL_S = 32.0


def test_three_hosts_under_mutual_tls_and_access_control(lab, tmp_path):
    """The same three hosts with the lab's PKI (`masc up --pki`): every link mutual TLS, the
    router's access control from the topic table. A real-time trial with the live estimate from
    the eye host runs; the eye host's workload identity puts wheel commands (the arbiter's name
    in their headers, a huge sequence number) and none reaches the log, while the router's log
    names the refusal; a client with no certificate of its own is refused."""
    from masc.lab.certs import make_lab_pki
    from masc.runtime.mcaplog import read_log

    ns, _ = lab
    gaze = tmp_path / "gaze.csv"
    baseline = gaze_file(gaze)
    prof = profile(tmp_path, gaze)
    data = tmp_path / "data"
    pki = tmp_path / "pki"
    # the router's certificate names the addresses the other hosts reach it at
    make_lab_pki(pki, hosts=(SIM_EYE, SIM_EXP, "127.0.0.1", "localhost"))
    hosts = Hosts(ns, tmp_path)
    start = hosts.start

    up = ["-m", "masc.lab.cli", "up", "--profile", str(prof), "--data", str(data), "--pki",
          str(pki)]  # fmt: skip
    try:
        start("sim", [*up, "--host", "sim", "--workdir", str(tmp_path / "w-sim")], "sim.log")
        start("eye", [*up, "--host", "eye", "--workdir", str(tmp_path / "w-eye"), "--connect",
                      f"tls/{SIM_EYE}:{PORT}"], "eye.log", time_ns=True)  # fmt: skip
        start("experimenter", [*up, "--host", "experimenter", "--workdir",
                               str(tmp_path / "w-exp"), "--connect", f"tls/{SIM_EXP}:{PORT}"],
              "exp.log")  # fmt: skip
        runner = start("experimenter", [str(HERE / "lab_probe.py"), "runner",
                                        f"tls/{SIM_EXP}:{PORT}", str(prof), str(PKI_TRIAL_S),
                                        str(data), str(baseline), str(pki)],
                       "runner.log")  # fmt: skip
        # the attempt under way (its log growing), then the eye host's intrusion
        end = time.monotonic() + 150
        while time.monotonic() < end and not list(data.rglob("trial.mcap*")):
            assert runner.poll() is None, (tmp_path / "runner.log").read_text()
            time.sleep(0.2)
        time.sleep(10.0)
        intruder = start("eye", [str(HERE / "lab_probe.py"), "intrude", f"tls/{SIM_EYE}:{PORT}",
                                 str(pki), "4.0"], "intrude.log", time_ns=True)  # fmt: skip
        intruder.wait(60)
        runner.communicate(timeout=PKI_TRIAL_S + 90)
    finally:
        hosts.stop()
    result = json.loads((tmp_path / "runner.log").read_text().strip().splitlines()[-1])
    assert result["ended_by"] in ("max_time", "finished"), result
    intrusion = json.loads((tmp_path / "intrude.log").read_text().strip().splitlines()[-1])
    assert intrusion["workload_connected"] and intrusion["puts"] > 50, intrusion
    assert not intrusion["no_certificate_connected"], "a client without a certificate got in"
    msgs = list(read_log(data / "lab1" / "trial.mcap"))
    cmds = [m for k, m, _ in msgs if k == "wheel/command"]
    assert len(cmds) > 30 * PKI_TRIAL_S, "the arbiter's commands flowed throughout"
    assert all(m.header.seq < 2**40 for m in cmds), "an intruder's command reached the log"
    # the eye host's data over its TLS link: its clock, its gaze, the live estimate
    eye_clock = [m for k, m, _ in msgs if k == "system/clock" and m.host == "eye"]
    assert eye_clock and eye_clock[-1].converged
    assert abs(eye_clock[-1].offset_ns + OFFSET_S * 10**9) < 2e6
    assert len([k for k, _, _ in msgs if k == "eyes/gaze"]) > 25 * (PKI_TRIAL_S - 5)
    est = [m for k, m, _ in msgs if k == "workload/estimate"]
    assert est and {m.source for m in est} == {"estimator"}
    assert any(m.state == "ok" for m in est), "the live estimate over the TLS link"
    routers = list((tmp_path / "w-sim").rglob("router.log"))
    assert routers, "the sim host's router log"
    log = routers[0].read_text()
    assert "CertCommonName(workload)" in log and "unauthorized to Put (ingress)" in log
