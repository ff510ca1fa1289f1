"""The installation self-check (services/autonomy/selfcheck.py, the end of `make setup`) and the
repair: comma-deps-acados' CasADi 3.6 files written over casadi 3.8.2's."""

from __future__ import annotations

import base64
import hashlib
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from casadi_scratch import REPO, build_scratch, scratch_env

from services.autonomy import selfcheck as ic

LOCKED = ic.locked_version("casadi")


def _run(args: list[str], env: dict[str, str] | None = None, timeout: float = 600):
    return subprocess.run(
        args, capture_output=True, text=True, env=env, cwd=str(REPO), timeout=timeout, check=False
    )


def test_casadi_version_comes_from_the_lock():
    assert LOCKED and ic.installed_version("casadi") == LOCKED
    assert f"casadi=={LOCKED}" in ic.casadi_fix()
    assert ic.locked_version("comma_deps_acados") == ic.installed_version("comma-deps-acados")


def test_file_hash_is_the_wheel_spec_encoding(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"hello\n")
    want = base64.urlsafe_b64encode(hashlib.sha256(b"hello\n").digest()).rstrip(b"=").decode()
    assert ic.file_hash(p) == want
    assert "=" not in want and "+" not in want and "/" not in want


def test_installed_casadi_matches_its_record():
    rep = ic.verify_record()
    assert rep.ok, ic.record_broken_message(rep)
    assert rep.checked > 1000
    # the files acados also ships are the ones found to be shared, and casadi's copies won
    assert "casadi/_casadi.so" in rep.owners
    assert rep.owners["casadi/_casadi.so"] == ["comma-deps-acados"]


def test_record_check_detects_a_tampered_file(tmp_path):
    good = build_scratch(tmp_path / "good")
    assert ic.verify_record(path=[str(good)]).ok
    real = (good / "casadi" / "casadi.py").resolve().read_bytes()
    bad = build_scratch(tmp_path / "bad", {"casadi/casadi.py": real + b"# changed\n"})
    rep = ic.verify_record(path=[str(bad)])
    assert not rep.ok
    assert rep.mismatched == ["casadi/casadi.py"] and rep.missing == []
    msg = ic.record_broken_message(rep)
    assert "casadi/casadi.py" in msg and f"casadi=={LOCKED}" in msg and "make repair" in msg
    # a removed file is reported as missing
    (bad / "casadi" / "casadi.py").unlink()
    rep = ic.verify_record(path=[str(bad)])
    assert rep.missing == ["casadi/casadi.py"]


def test_ipopt_message_blames_acados_only_when_the_files_differ():
    """In this (repaired) environment the files match: the message says so instead."""
    msg = ic.ipopt_broken_message("Plugin 'ipopt' is not found.")
    assert "files match its RECORD" in msg and "overwritten" not in msg
    assert msg.endswith(f"Fix: {ic.casadi_fix()}")
    assert "overwritten by comma-deps-acados" in ic.ipopt_broken_message("x", ["comma-deps-acados"])


def test_real_install_passes_the_self_check():
    r = _run([sys.executable, "-m", "services.autonomy.selfcheck"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Solve_Succeeded" in r.stdout
    if ic.installed_version("comma-deps-acados"):
        assert "acados" in r.stdout and "SQP status 0" in r.stdout


def test_scratch_copy_alone_keeps_ipopt_working(tmp_path):
    """Control for the test below: the symlinked scratch copy itself loads the IPOPT plugin."""
    site = build_scratch(tmp_path / "good")
    res = ic.run_probe("ipopt", env=scratch_env(site))
    assert res.ok, res.detail
    assert res.info["casadi_file"].startswith(str(site))


def test_acados_files_over_casadi_fail_the_self_check(acados_overwritten):
    env = scratch_env(acados_overwritten)
    r = _run([sys.executable, "-m", "services.autonomy.selfcheck", "--no-acados"], env=env)
    assert r.returncode == 1, r.stdout + r.stderr
    fails = [ln for ln in r.stderr.splitlines() if ln.startswith("self-check: FAIL")]
    assert len(fails) == 2, r.stderr
    record, ipopt = fails
    assert "casadi/_casadi.so" in record and "overwritten by comma-deps-acados" in record
    assert "Plugin 'ipopt' is not found" in ipopt
    assert "`import casadi` gives 3.6" in ipopt
    for line in fails:
        assert f"make repair (reinstalls casadi=={LOCKED} last" in line.replace("`", "")


def test_autonomy_gives_the_same_message_on_start(acados_overwritten):
    code = (
        "from services.autonomy.nmpc import make_backend\n"
        "from services.autonomy.nmpc_model import load_nmpc_params\n"
        "try:\n"
        "    make_backend(load_nmpc_params({'backend': 'ipopt'}))\n"
        "except RuntimeError as exc:\n"
        "    print('ERROR', exc)\n"
    )
    r = _run([sys.executable, "-c", code], env=scratch_env(acados_overwritten))
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("ERROR")]
    assert line, r.stdout + r.stderr
    want = ic.ipopt_broken_message("Plugin 'ipopt' is not found.", ["comma-deps-acados"])
    problem = want.split(" (")[0]
    assert problem in line[0]
    assert "overwritten by comma-deps-acados" in line[0]
    assert f"Fix: {ic.casadi_fix()}" in line[0]


def test_acados_that_does_not_load_gives_the_message(monkeypatch):
    from services.autonomy import nmpc
    from services.autonomy.nmpc_model import load_nmpc_params

    monkeypatch.setitem(sys.modules, "acados", None)  # import acados -> ModuleNotFoundError
    with pytest.raises(RuntimeError) as err:
        nmpc.make_backend(load_nmpc_params({"backend": "acados"}))
    assert str(err.value) == ic.acados_missing_message()
    assert "comma-deps-acados" in str(err.value) and "Fix:" in str(err.value)


def test_probe_process_that_dies_is_a_failure(tmp_path):
    site = tmp_path / "crash"
    (site / "casadi").mkdir(parents=True)
    (site / "casadi" / "__init__.py").write_text("import os\nos.kill(os.getpid(), 11)\n")
    res = ic.run_probe("ipopt", env=scratch_env(site))
    assert not res.ok
    assert "signal 11" in res.detail and "Fix:" in res.detail


# --- the installer itself (needs the package registry) ----------------------------------------
def _registry_reachable() -> str | None:
    for host in ("pypi.org", "files.pythonhosted.org"):
        try:
            socket.create_connection((host, 443), timeout=5).close()
        except OSError as exc:
            return f"{host}:443 unreachable ({exc})"
    return None


@pytest.mark.slow
def test_acados_installed_last_then_repair(tmp_path):
    """The project's install in a fresh venv, then comma-deps-acados forced on top (the bad order
    of issue 12, made deterministic), then the Makefile's repair step."""
    why = _registry_reachable()
    if why:
        pytest.skip(f"the installer needs the package registry: {why}")
    if shutil.which("make") is None:
        pytest.skip("make not installed")
    acados = ic.locked_version("comma-deps-acados")
    if not acados:
        pytest.skip("requirements.lock has no comma-deps-acados")
    venv = tmp_path / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    r = _run(["make", "-C", str(REPO), "setup", f"VENV={venv}"], env=env, timeout=1800)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    py, uv = str(venv / "bin" / "python"), str(venv / "bin" / "uv")
    r = _run([uv, "pip", "install", "--python", py, "-q", "--reinstall", "--no-deps",
              f"comma-deps-acados=={acados}"], env=env)  # fmt: skip
    assert r.returncode == 0, r.stderr
    check = [py, "-m", "services.autonomy.selfcheck", "--no-acados"]
    r = _run(check, env=env)
    assert r.returncode == 1 and "overwritten by comma-deps-acados" in r.stderr, r.stderr
    r = _run(["make", "-C", str(REPO), "repair", f"VENV={venv}"], env=env, timeout=1800)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    r = _run(check, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"casadi {LOCKED}" in r.stdout and "Solve_Succeeded" in r.stdout
    assert Path(venv / ".installed").exists()
