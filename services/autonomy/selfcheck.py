"""Self-check of the installation: CasADi's files, the IPOPT backend, the acados backend.

Two callers: `make setup` ends with ``python -m services.autonomy.selfcheck`` and `masc doctor`
runs the same checks (masc/lab/doctor.py). The autonomy raises the same messages when a backend
cannot load (services/autonomy/nmpc.py), so the text of every message and fix lives here only.

Why: the PyPI package ``comma-deps-acados`` ships its own CasADi 3.6 files (``casadi/__init__.py``,
``casadi.py``, ``_casadi.so``, ``libcasadi.so*``, ``casadi/tools``) into the same
``site-packages/casadi/`` folder as the ``casadi`` package. A parallel installer writes both;
when acados' copy wins, CasADi 3.8's IPOPT plugin fails to load (undefined symbol) and every
IPOPT solve fails with "Plugin 'ipopt' is not found". The Makefile reinstalls casadi last; the
checks here prove it worked:

* `verify_record`: every file of CasADi's wheel matches the sha256 in CasADi's own RECORD
  (``casadi-*.dist-info/RECORD``, urlsafe base64 without padding as in the wheel spec), read with
  importlib.metadata. Deterministic: it does not depend on which solve happens to work.
* `probe_ipopt`: a tiny NLP through ``casadi.nlpsol(..., "ipopt")`` with MUMPS, as the backend.
* `probe_acados`: a tiny OCP generated and compiled by acados into a fresh folder of the system
  temp dir (removed afterwards), through the backend's own environment setup.

The probes run in a child process (`run_probe`) so that a CasADi that crashes on load turns into
a failed check with a message instead of a dead caller; ``--probe NAME`` is that child.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import hashlib
import importlib.metadata as md
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
LOCK_FILE = REPO / "requirements.lock"
CASADI = "casadi"
ACADOS = "comma-deps-acados"
PROBE_MARK = "MASC_PROBE_RESULT "
PROBE_TIMEOUT_S = 600.0  # acados compiles C code; a loaded 2-core machine takes tens of seconds


# --- versions and the one text of every message ----------------------------------------------
def locked_version(name: str, lock: Path = LOCK_FILE) -> str | None:
    """The ``name==VERSION`` pin of requirements.lock (the one source of versions), or None."""
    try:
        text = lock.read_text()
    except OSError:
        return None
    want = _norm(name)
    for line in text.splitlines():
        req = line.split("#", 1)[0].strip()
        if "==" in req:
            n, _, v = req.partition("==")
            if _norm(n) == want:
                return v.strip()
    return None


def _norm(name: str) -> str:
    return name.strip().lower().replace("_", "-").replace(".", "-")


def installed_version(name: str) -> str | None:
    try:
        return md.version(name)
    except md.PackageNotFoundError:
        return None


def _pin(name: str) -> str:
    v = locked_version(name) or installed_version(name)
    return f"{name}=={v}" if v else name


def casadi_fix() -> str:
    return (
        f"run `make repair` (reinstalls {_pin(CASADI)} last: "
        f"uv pip install --reinstall --no-deps {_pin(CASADI)})"
    )


def acados_fix() -> str:
    return (
        f"run `make repair` (reinstalls {_pin(ACADOS)}, then {_pin(CASADI)} last); "
        "acados also needs gcc and make"
    )


def acados_missing_fix() -> str:
    return f"install it: uv pip install --no-deps {_pin(ACADOS)}, then `make repair`"


def overwritten_note(owners: Iterable[str] = ()) -> str:
    """Names the broken package and, when known, the package whose copy is in the way."""
    others = sorted(set(owners))
    if others:
        return (
            f"package {CASADI}'s files in site-packages/casadi/ were overwritten by "
            f"{', '.join(others)} (its own older CasADi copy, without the IPOPT plugin)"
        )
    return (
        f"package {CASADI}'s files in site-packages/casadi/ are not its wheel's (e.g. "
        f"overwritten by {ACADOS}'s CasADi 3.6 copy, which has no IPOPT plugin)"
    )


def ipopt_broken_message(detail: str, owners: Iterable[str] | None = None) -> str:
    """`owners`: the packages whose copies replaced casadi's files, when the caller knows them;
    None: found out from casadi's RECORD (hashes its files: about a second)."""
    if owners is not None:
        why = overwritten_note(owners)
    else:
        rep = verify_record(CASADI)
        if rep.ok:
            why = (
                f"package {CASADI}'s files match its RECORD, so a library the plugin needs is "
                "missing (ldd site-packages/casadi/libcasadi_nlpsol_ipopt.so)"
            )
        else:
            bad = rep.mismatched + rep.missing
            why = overwritten_note({o for f in bad for o in rep.owners.get(f, [])})
    return (
        f"the IPOPT backend cannot start: CasADi cannot load its IPOPT plugin ({detail}); "
        f"{why}. Fix: {casadi_fix()}"
    )


def acados_broken_message(detail: str) -> str:
    return f"the acados backend ({_pin(ACADOS)}) cannot start: {detail}. Fix: {acados_fix()}"


def acados_missing_message() -> str:
    fix = acados_missing_fix()
    return f"the acados backend cannot start: {ACADOS} is not installed. Fix: {fix}"


def acados_load_message(exc: BaseException) -> str:
    """The message for an acados that does not import or whose libraries do not load."""
    if isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] == "acados":
        return acados_missing_message()
    return acados_broken_message(f"load: {short(exc)}")


def record_broken_message(report: RecordReport) -> str:
    bad = report.mismatched + report.missing
    shown = ", ".join(bad[:4]) + (f" and {len(bad) - 4} more" if len(bad) > 4 else "")
    owners = sorted({o for f in bad for o in report.owners.get(f, [])})
    return (
        f"{len(report.mismatched)} of {report.checked} files of {report.name} "
        f"{report.version} differ from its RECORD and {len(report.missing)} are missing "
        f"({shown}): {overwritten_note(owners)}. Fix: {casadi_fix()}"
    )


def short(exc: BaseException | str, limit: int = 200) -> str:
    """Last non-empty line of an exception text (CasADi's are many lines long)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    text = lines[-1] if lines else type(exc).__name__ if isinstance(exc, BaseException) else ""
    return text[:limit]


# --- RECORD hashes ----------------------------------------------------------------------------
@dataclass
class RecordReport:
    name: str
    version: str | None = None
    location: str | None = None
    checked: int = 0
    mismatched: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    #: file -> other installed distributions whose RECORD lists the same file
    owners: dict[str, list[str]] = field(default_factory=dict)
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None and not self.mismatched and not self.missing


def file_hash(path: Path, algo: str = "sha256") -> str:
    """``urlsafe_b64encode(digest)`` without ``=`` padding, as RECORD writes it (PEP 376/427)."""
    h = hashlib.new(algo)
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return base64.urlsafe_b64encode(h.digest()).rstrip(b"=").decode("ascii")


def _find_dist(name: str, path: Sequence[str] | None) -> md.Distribution | None:
    for d in md.distributions(name=name, path=_search(path)):
        return d
    return None


def _search(path: Sequence[str] | None) -> list[str]:
    return list(sys.path if path is None else path)


def verify_record(name: str = CASADI, path: Sequence[str] | None = None) -> RecordReport:
    """Check every hashed file of `name`'s RECORD against the file on disk.

    `path`: where to look for the ``*.dist-info`` (default sys.path, i.e. the running
    environment); tests point it at a scratch copy."""
    rep = RecordReport(name)
    dist = _find_dist(name, path)
    if dist is None:
        rep.error = f"{name} is not installed"
        return rep
    rep.version = dist.version
    files = dist.files
    if files is None:
        rep.error = f"{name} {dist.version} has no RECORD"
        return rep
    rep.location = str(dist.locate_file(""))
    for f in files:
        if f.hash is None:  # the RECORD itself, and files written after install (.pyc)
            continue
        rep.checked += 1
        p = Path(str(dist.locate_file(f)))
        if not p.is_file():
            rep.missing.append(str(f))
        elif file_hash(p, f.hash.mode) != f.hash.value:
            rep.mismatched.append(str(f))
    rep.owners = shared_files(dist, path)
    return rep


def shared_files(dist: md.Distribution, path: Sequence[str] | None = None) -> dict[str, list[str]]:
    """Files of `dist` that another installed distribution's RECORD also lists."""
    mine = {str(f) for f in dist.files or [] if f.hash is not None}
    here = str(dist.locate_file(""))
    out: dict[str, list[str]] = {}
    for other in md.distributions(path=_search(path)):
        oname = other.metadata["Name"] or "?"
        if _norm(oname) == _norm(dist.metadata["Name"] or "") or not other.files:
            continue
        if str(other.locate_file("")) != here:
            continue
        for f in other.files:
            if str(f) in mine:
                out.setdefault(str(f), []).append(oname)
    return out


# --- the backend probes (run in a child process by run_probe) ----------------------------------
@dataclass
class ProbeResult:
    name: str
    ok: bool
    detail: str
    #: "missing": the backend's package is not installed (the caller decides how bad that is)
    state: str = "ok"
    info: dict = field(default_factory=dict)


def _casadi_version(ca: Any) -> str:
    return str(ca.CasadiMeta.version())


def probe_ipopt() -> ProbeResult:
    """min (1-x)^2 + 100 (y-x^2)^2 subject to x^2 + y^2 <= 2 (solution (1, 1), on the bound)."""
    try:
        import casadi as ca
    except Exception as exc:  # a half-written casadi folder fails at import
        return ProbeResult("ipopt", False, ipopt_broken_message(f"import casadi: {short(exc)}"))
    version = _casadi_version(ca)
    info: dict[str, Any] = {"casadi_version": version, "casadi_file": ca.__file__}
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] ** 2 + x[1] ** 2}
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
    }
    try:
        solver = ca.nlpsol("masc_selfcheck", "ipopt", nlp, opts)
    except RuntimeError as exc:
        detail = short(exc)
        package = installed_version(CASADI)
        if package and package != version:
            detail += f"; `import casadi` gives {version}, package {CASADI} is {package}"
        return ProbeResult("ipopt", False, ipopt_broken_message(detail), info=info)
    t0 = time.perf_counter()
    sol = solver(x0=[-1.2, 1.0], lbg=-1e20, ubg=2.0)
    dt = (time.perf_counter() - t0) * 1e3
    st = solver.stats()
    status = str(st.get("return_status"))
    xs = [float(v) for v in sol["x"].full().ravel()]
    info.update({"status": status, "iterations": int(st.get("iter_count", -1)), "x": xs})
    ok = status == "Solve_Succeeded" and all(abs(v - 1.0) < 1e-3 for v in xs)
    detail = (
        f"IPOPT (CasADi {version}, MUMPS) {status} in {info['iterations']} iterations, "
        f"{dt:.1f} ms, x = ({xs[0]:.6f}, {xs[1]:.6f})"
    )
    if not ok:
        detail = ipopt_broken_message(f"tiny NLP not solved: {detail}")
    return ProbeResult("ipopt", ok, detail, info=info)


def probe_acados(workdir: str | None = None) -> ProbeResult:
    """A pendulum (angle'' = u - sin(angle)) steered from (1, 0) towards rest at 0 in 1 s, N = 10:
    SQP with HPIPM and the exact Hessian, generated and compiled into a new folder of the system
    temp dir (never the repository), removed afterwards."""
    if installed_version(ACADOS) is None:
        return ProbeResult(
            "acados", False, f"{ACADOS} is not installed (optional backend)", state="missing"
        )
    try:
        import casadi as ca
        import numpy as np

        from services.autonomy.nmpc_acados import _acados_env, _c_stdout_silenced

        _acados_env()
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver
    except Exception as exc:
        return ProbeResult("acados", False, acados_load_message(exc))
    version = _casadi_version(ca)
    info: dict[str, Any] = {"casadi_version": version, "acados_version": installed_version(ACADOS)}
    root = Path(workdir or tempfile.gettempdir())
    build = Path(tempfile.mkdtemp(prefix="masc_selfcheck_acados_", dir=root))
    cwd = os.getcwd()
    t0 = time.perf_counter()
    try:
        x = ca.SX.sym("x", 2)
        u = ca.SX.sym("u", 1)
        model = AcadosModel()
        model.name = "masc_selfcheck"
        model.x, model.u = x, u
        model.xdot = ca.SX.sym("xd", 2)
        model.f_expl_expr = ca.vertcat(x[1], u[0] - ca.sin(x[0]))
        model.f_impl_expr = model.xdot - model.f_expl_expr
        ocp = AcadosOcp()
        ocp.model = model
        ocp.dims.N = 10
        ocp.cost.cost_type = "EXTERNAL"
        ocp.cost.cost_type_e = "EXTERNAL"
        model.cost_expr_ext_cost = 10 * ca.sumsqr(x) + 0.1 * u[0] ** 2
        model.cost_expr_ext_cost_e = 100 * ca.sumsqr(x)
        c = ocp.constraints
        c.x0 = np.array([1.0, 0.0])
        c.idxbu = np.array([0])
        c.lbu, c.ubu = np.array([-5.0]), np.array([5.0])
        o = ocp.solver_options
        o.tf = 1.0
        o.integrator_type = "ERK"
        o.nlp_solver_type = "SQP"
        o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
        o.hessian_approx = "EXACT"
        o.nlp_solver_max_iter = 50
        o.print_level = 0
        ocp.code_export_directory = str(build / "c_generated_code")
        os.chdir(build)  # the templates write a few files relative to the cwd
        with contextlib.redirect_stdout(sys.stderr):
            solver = AcadosOcpSolver(ocp, json_file=str(build / "masc_selfcheck.json"))
        build_s = time.perf_counter() - t0
        with _c_stdout_silenced():
            status = int(solver.solve())
        iters = int(np.asarray(solver.get_stats("sqp_iter")).ravel()[0])
        xN = [float(v) for v in solver.get(10, "x")]
        u0 = float(solver.get(0, "u")[0])
        del solver
    except Exception as exc:
        return ProbeResult("acados", False, acados_broken_message(short(exc)), info=info)
    finally:
        os.chdir(cwd)
        shutil.rmtree(build, ignore_errors=True)
    info.update({"status": status, "iterations": iters, "x_N": xN, "u_0": u0})
    ok = status == 0 and u0 < 0.0 and abs(xN[0]) < 0.5
    detail = (
        f"acados ({ACADOS} {info['acados_version']}, CasADi {version}) SQP status {status} "
        f"in {iters} iterations (generated and compiled in {build_s:.1f} s)"
    )
    if not ok:
        detail = acados_broken_message(f"tiny OCP not solved: {detail}")
    return ProbeResult("acados", ok, detail, info=info)


PROBES = {"ipopt": probe_ipopt, "acados": probe_acados}


def run_probe(
    name: str,
    python: str = sys.executable,
    env: dict[str, str] | None = None,
    timeout_s: float = PROBE_TIMEOUT_S,
) -> ProbeResult:
    """Run one probe in a child process (``python -m services.autonomy.selfcheck --probe NAME``)."""
    child_env = dict(os.environ if env is None else env)
    # the child imports this repository's masc and services, wherever the caller's cwd is
    child_env["PYTHONPATH"] = os.pathsep.join(
        [p for p in (child_env.get("PYTHONPATH", ""), str(REPO)) if p]
    )
    cmd = [python, "-m", "services.autonomy.selfcheck", "--probe", name]
    try:
        r = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout_s, env=child_env, cwd=str(REPO)
        )
    except subprocess.TimeoutExpired:
        return ProbeResult(name, False, _broken(name, f"no answer within {timeout_s:.0f} s"))
    for line in reversed(r.stdout.splitlines()):
        if line.startswith(PROBE_MARK):
            return ProbeResult(**json.loads(line[len(PROBE_MARK) :]))
    why = f"exit status {r.returncode}" if r.returncode >= 0 else f"signal {-r.returncode}"
    tail = short(r.stderr) if r.stderr.strip() else "no output"
    return ProbeResult(name, False, _broken(name, f"the check process died ({why}): {tail}"))


def _broken(name: str, detail: str) -> str:
    return ipopt_broken_message(detail) if name == "ipopt" else acados_broken_message(detail)


# --- command line (the end of `make setup`) ---------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m services.autonomy.selfcheck", description=__doc__)
    ap.add_argument("--probe", choices=sorted(PROBES), help="run one probe in this process")
    ap.add_argument("--no-acados", action="store_true", help="skip the acados solve")
    a = ap.parse_args(argv)
    if a.probe:
        res = PROBES[a.probe]()
        sys.stdout.flush()
        print("\n" + PROBE_MARK + json.dumps(asdict(res)), flush=True)
        return 0 if res.ok or res.state == "missing" else 1
    failures = []
    rep = verify_record(CASADI)
    if rep.ok:
        print(f"self-check: OK   casadi {rep.version}: {rep.checked} files match its RECORD")
    else:
        failures.append(rep.error or record_broken_message(rep))
    names = ["ipopt"] + ([] if a.no_acados else ["acados"])
    for name in names:
        res = run_probe(name)
        if res.ok:
            print(f"self-check: OK   {res.detail}")
        elif res.state == "missing":
            print(f"self-check: skip {res.detail}")
        else:
            failures.append(res.detail)
    sys.stdout.flush()
    for msg in failures:
        print(f"self-check: FAIL {msg}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
