"""Two hosts in network namespaces made by the test (veth link, router on the 'sim' host, the
workload service on the 'eyes' host): data crosses the link; a cut link stops it and the
consumer sees the input go stale; restoring the link recovers without manual action; added delay
and loss keep it flowing with gaps counted."""

import json
import os
import shutil
import subprocess
import sys
import time

import pytest

from schemas import TOPICS, TrialConfig

pytestmark = [
    pytest.mark.bus,
    pytest.mark.slow,
    pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None, reason="needs root + ip"),
]

SIM_IP, EYE_IP = "10.231.77.1", "10.231.77.2"  # addresses inside the test's own namespaces only


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True)


@pytest.fixture
def hosts():
    tag = str(os.getpid())[-5:]
    sim, eye = f"masc-sim-{tag}", f"masc-eye-{tag}"
    vs, ve = f"ms{tag}", f"me{tag}"
    try:
        sh("ip", "netns", "add", sim)
        sh("ip", "netns", "add", eye)
        sh("ip", "link", "add", vs, "type", "veth", "peer", "name", ve)
        sh("ip", "link", "set", vs, "netns", sim)
        sh("ip", "link", "set", ve, "netns", eye)
        for ns, dev, ip in ((sim, vs, SIM_IP), (eye, ve, EYE_IP)):
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "addr", "add", f"{ip}/30", "dev", dev)
            sh("ip", "-n", ns, "link", "set", dev, "up")
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"network namespaces unavailable: {exc.stderr.decode().strip()}")
    yield {"sim": sim, "eye": eye, "eye_dev": ve}
    subprocess.run(["ip", "netns", "del", sim], capture_output=True)
    subprocess.run(["ip", "netns", "del", eye], capture_output=True)


def _in(ns: str, *argv: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, *argv], **kw)


def test_link_cut_and_restore_across_hosts(hosts, tmp_path):
    ep = f"tcp/{SIM_IP}:7447"
    router = _in(hosts["sim"], "-m", "masc.runtime.router", "--listen", ep, stdout=subprocess.PIPE)
    router.stdout.readline()
    cfg = TrialConfig(trial_id="mh", workload="known:60", t0_mono_ns=time.monotonic_ns())
    (tmp_path / "c.json").write_text(cfg.model_dump_json())
    svc = _in(hosts["eye"], "-m", "masc.runtime.service", "services.workload", "--connect", ep)
    probe_s = 26.0
    cfg_file = str(tmp_path / "c.json")
    probe = _in(hosts["sim"], "tests/system/netprobe.py", ep, str(probe_s), cfg_file,
                stdout=subprocess.PIPE, text=True, cwd=os.getcwd())  # fmt: skip
    t0 = time.monotonic()
    try:
        time.sleep(6.0)
        t_cut = time.monotonic()
        sh("ip", "-n", hosts["eye"], "link", "set", hosts["eye_dev"], "down")
        time.sleep(3.0)
        t_restore = time.monotonic()
        sh("ip", "-n", hosts["eye"], "link", "set", hosts["eye_dev"], "up")
        time.sleep(7.0)
        t_netem = time.monotonic()
        # delay and loss, where the kernel has sch_netem (not every machine's kernel does)
        netem = subprocess.run(
            ["ip", "netns", "exec", hosts["eye"], "tc", "qdisc", "add", "dev", hosts["eye_dev"],
             "root", "netem", "delay", "40ms", "loss", "10%"], capture_output=True,
        ).returncode == 0  # fmt: skip
        out, _ = probe.communicate(timeout=probe_s + 20)
    finally:
        for p in (svc, router, probe):
            if p.poll() is None:
                p.terminate()
                p.wait(5)
    lines = [json.loads(x) for x in out.splitlines() if x.strip()]
    msgs, summary = lines[:-1], lines[-1]
    assert msgs and all(m["w"] == 60.0 for m in msgs), "estimates crossed the link"
    ts = [m["t"] for m in msgs]
    before = [t for t in ts if t < t_cut]
    assert len(before) > 20, "flowing at 10 Hz before the cut"
    stale_after = TOPICS["workload/estimate"].stale_after_s
    during = [t for t in ts if t_cut + 0.3 < t < t_restore]
    assert not during, "nothing arrives while the link is down"
    gap = min(t for t in ts if t > t_cut + 0.3) - max(before)
    assert gap > stale_after, "the consumer's input went stale (beyond its deadline)"
    resumed = [t for t in ts if t_restore < t < t_netem]
    assert resumed and resumed[0] - t_restore < 6.0, "recovered with no manual action"
    lossy = [t for t in ts if t > t_netem + 1.0]
    assert len(lossy) > 20, "still flowing (with delay and loss where netem exists)"
    if netem:
        assert summary["gaps"].get("workload/estimate", 0) >= 1, "lost messages counted as gaps"
    assert t0 < t_cut
