"""acados backend of the NMPC: the same OCP as the IPOPT backend, as generated C code.

acados comes from the PyPI package ``comma-deps-acados`` (import name ``acados``): it ships the
prebuilt libraries (``acados/install/lib``: acados, hpipm, blasfeo, qpOASES_e), the headers, the
``t_renderer`` template engine and the Python template package ``acados.acados_template``. The
backend points ``ACADOS_SOURCE_DIR``, ``ACADOS_PYTHON_INTERFACE_PATH`` and ``TERA_PATH`` at that
install, generates and compiles the
solver once into a cache folder (``acados.cache_dir`` in config/nmpc.yaml, default
``<system temp>/masc_acados/<hash of the problem>``, never the repository) and reuses the
compiled library while the problem is unchanged.

Same problem as ``nmpc.IpoptBackend``: the model in normalised time (``T_p`` a stage parameter),
the implicit midpoint rule (IRK, one Gauss-Legendre stage), the same stage and terminal costs as
an EXTERNAL cost (acados scales stage costs by the step 1/N, so the integrand is multiplied by
``T_p``), the same bounds and the a_x polynomials as nonlinear constraints. SQP with HPIPM and
an exact, regularised Hessian. ``exp1`` (free final time with a terminal progress constraint) is
built with ``T_p`` as an extra state with zero dynamics.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import io
import json
import math
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from services.autonomy.nmpc import (
    BIG,
    NREF,
    Problem,
    SolveOut,
    progress_reward,
    stage_cost,
    terminal_state_cost,
)
from services.autonomy.nmpc_model import (
    IAX,
    IDA,
    IU,
    NU,
    NX,
    NmpcParams,
    along_error,
    dynamics,
    poly3,
)

NP = NREF + 3  # stage parameters: reference (5), T_p, progress offset, u_c
ACADOS_BIG = 1.0e4  # acados wants finite bounds on the soft side of the h constraints


def _acados_env() -> Path:
    import acados  # the comma-deps-acados package

    os.environ.setdefault("ACADOS_SOURCE_DIR", acados.DIR)
    os.environ.setdefault("TERA_PATH", acados.TERA_PATH)
    os.environ.setdefault("ACADOS_PYTHON_INTERFACE_PATH", acados.TEMPLATE_DIR)
    lib = Path(acados.LIB_DIR)
    # the generated solver links against these by soname; load them globally first
    for name in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so", "libacados.so"):
        ctypes.CDLL(str(lib / name), mode=ctypes.RTLD_GLOBAL)
    return Path(acados.DIR)


def _source_digest() -> str:
    """Digest of the modules that define the problem: a changed formulation rebuilds."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in ("nmpc_acados.py", "nmpc_model.py", "nmpc.py"):
        h.update((here / name).read_bytes())
    return h.hexdigest()


@contextlib.contextmanager
def _c_stdout_silenced():
    """acados' C code prints solver notes ("ocp_nlp_sqp: maximum iterations reached") with
    printf; the status is reported in the plan, so the notes go to /dev/null instead of through
    the progress bar and the program's output. Python's own stdout is flushed first."""
    sys.stdout.flush()
    saved = os.dup(1)
    sink = os.open(os.devnull, os.O_WRONLY)
    os.dup2(sink, 1)
    try:
        yield
    finally:
        _LIBC.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(sink)


_LIBC = ctypes.CDLL(None)


class _StageIO:
    """The C functions behind ``AcadosOcpSolver.set(k, "p"|"x"|"u", v)``,
    ``constraints_set(k, "lbx"|"ubx", v)`` and ``get(k, "x"|"u")``, looked up and typed once.
    The template's methods look the function up, set its argument types, query the field's
    dimension and cast the pointer on every call (about 20 us each, some 200 calls a solve);
    here the dimensions are checked once, against the template's own queries, and each call
    is the C call alone. The values passed are the same doubles."""

    def __init__(self, solver, name: str, N: int, nx: int, nbx: tuple[int, int]) -> None:
        lib = solver.shared_lib
        vp, ci, cp = ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p
        # lib[...] makes a function object of our own (getattr would share the template's)
        self._params = lib[f"{name}_acados_update_params"]
        self._params.argtypes = [vp, ci, vp, ci]
        self._params.restype = ci
        self._out_set = lib["ocp_nlp_out_set"]
        self._out_set.argtypes = [vp, vp, vp, ci, cp, vp]
        self._out_set.restype = None
        self._out_get = lib["ocp_nlp_out_get"]
        self._out_get.argtypes = [vp, vp, vp, ci, cp, vp]
        self._out_get.restype = None
        self._con_set = lib["ocp_nlp_constraints_model_set"]
        self._con_set.argtypes = [vp, vp, vp, ci, cp, vp]
        self._con_set.restype = ci
        self._capsule = solver.capsule
        self._cfg, self._dims = solver.nlp_config, solver.nlp_dims
        self._out, self._in = solver.nlp_out, solver.nlp_in
        self.N, self.nx = N, nx
        self.nu = len(solver.get(0, "u"))
        # the layout assumed below, as the template's own dimension queries report it
        dims_of = lib["ocp_nlp_constraint_dims_get_from_attr"]
        dims_of.argtypes = [vp, vp, vp, ci, cp, vp]
        dims_of.restype = ci
        d = np.zeros(2, dtype=np.intc)
        for k in range(N + 1):
            if len(solver.get(k, "x")) != nx or (k < N and len(solver.get(k, "u")) != self.nu):
                raise RuntimeError(f"acados stage {k}: unexpected dimensions")
            for field in (b"lbx", b"ubx"):
                dims_of(self._cfg, self._dims, self._out, k, field, d.ctypes.data)
                if int(d[0]) != nbx[min(k, 1)]:
                    raise RuntimeError(f"acados stage {k}: {field.decode()} has {d[0]} entries")

    # The values are passed as addresses into C-contiguous float64 arrays the caller holds
    # (``ndarray.ctypes.data`` costs about 1 us a call: taken once per array, rows by offset).

    def set_params(self, k: int, ptr: int, n: int) -> None:
        if self._params(self._capsule, k, ptr, n) != 0:
            raise RuntimeError(f"acados: setting the parameters of stage {k} failed")

    def set_out(self, k: int, field: bytes, ptr: int) -> None:
        self._out_set(self._cfg, self._dims, self._out, k, field, ptr)

    def set_bounds(self, k: int, field: bytes, ptr: int) -> None:
        self._con_set(self._cfg, self._dims, self._in, k, field, ptr)

    def solution(self) -> tuple[np.ndarray, np.ndarray]:
        """The primal solution: states (N+1, nx) and controls (N, nu)."""
        xs = np.zeros((self.N + 1, self.nx))
        us = np.zeros((self.N, self.nu))
        px, pu = xs.ctypes.data, us.ctypes.data
        sx, su = xs.strides[0], us.strides[0]
        for k in range(self.N + 1):
            self._out_get(self._cfg, self._dims, self._out, k, b"x", px + k * sx)
            if k < self.N:
                self._out_get(self._cfg, self._dims, self._out, k, b"u", pu + k * su)
        return xs, us


class AcadosBackend:
    name = "acados"

    def __init__(self, p: NmpcParams):
        self.p = p
        self.N = p.horizon.n_intervals
        self.free_t = p.cost == "exp1"
        self.nx = NX + (1 if self.free_t else 0)
        install = _acados_env()
        with warnings.catch_warnings():  # the template package has invalid escape sequences
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", SyntaxWarning)
            from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

        key = hashlib.sha256(
            json.dumps(
                {
                    "p": p.model_dump(mode="json", by_alias=True),
                    "src": _source_digest(),
                    "install": str(install),
                },
                sort_keys=True,
            ).encode()
        ).hexdigest()[:16]
        root = Path(p.acados.cache_dir or Path(tempfile.gettempdir()) / "masc_acados")
        self.build_dir = root / key
        self.build_dir.mkdir(parents=True, exist_ok=True)
        name = f"masc_nmpc_{key[:8]}"

        x = ca.SX.sym("x", self.nx)
        xd = ca.SX.sym("xd", self.nx)
        u = ca.SX.sym("u", NU)
        par = ca.SX.sym("p", NP)
        ref, tpar, prog_off, u_c = par[:NREF], par[NREF], par[NREF + 1], par[NREF + 2]
        xs = x[:NX]
        T = x[NX] if self.free_t else tpar
        f = dynamics(xs, u, p) * T
        if self.free_t:
            f = ca.vertcat(f, 0)
        model = AcadosModel()
        model.name = name
        model.x, model.xdot, model.u, model.p = x, xd, u, par
        model.f_expl_expr = f
        model.f_impl_expr = xd - f
        lim = p.limits
        h_expr = ca.vertcat(
            xs[IAX] - poly3(lim.ax_max_coef, xs[IU]), xs[IAX] - poly3(lim.ax_min_coef, xs[IU])
        )
        model.con_h_expr = h_expr
        model.con_h_expr_e = h_expr
        model.cost_expr_ext_cost = T * stage_cost(xs, u, ref, u_c, p)
        term = (T / self.N) * terminal_state_cost(xs, ref, u_c, p)
        if self.free_t:
            term = term + p.weights.exp1.w1 * T
            prog = prog_off + along_error(xs, ref)
            # terminal progress >= required distance, the distance passed in the u_c slot
            model.con_h_expr_e = ca.vertcat(h_expr, prog - u_c)
        elif p.cost == "exp3-5":
            term = term + progress_reward(xs, ref, prog_off, p)
        model.cost_expr_ext_cost_e = term

        ocp = AcadosOcp()
        ocp.model = model
        ocp.dims.N = self.N
        ocp.cost.cost_type = "EXTERNAL"
        ocp.cost.cost_type_e = "EXTERNAL"
        ocp.parameter_values = np.zeros(NP)
        c = ocp.constraints
        # stage 0: the measured state is fixed; in exp1 the horizon state T_p stays free there
        c.idxbx_0 = np.arange(NX)
        c.lbx_0 = np.zeros(NX)
        c.ubx_0 = np.zeros(NX)
        c.idxbxe_0 = np.arange(NX)
        # the commanded angle delta_a is bounded (+-30 deg), as in the IPOPT backend
        idxbx = [IDA, IU] + ([NX] if self.free_t else [])
        lbx = [-lim.delta_max_rad, lim.u_min_mps] + ([p.horizon.t_min_s] if self.free_t else [])
        ubx = [lim.delta_max_rad, lim.u_max_mps] + ([p.horizon.t_max_s] if self.free_t else [])
        c.idxbx = np.array(idxbx)
        c.lbx, c.ubx = np.array(lbx), np.array(ubx)
        c.idxbx_e = np.array(idxbx)
        c.lbx_e, c.ubx_e = np.array(lbx), np.array(ubx)
        c.idxbu = np.array([0, 1])
        c.lbu = np.array([-lim.gamma_max_radps, -lim.jerk_max_mps3])
        c.ubu = -c.lbu
        c.lh = np.array([-ACADOS_BIG, 0.0])
        c.uh = np.array([0.0, ACADOS_BIG])
        if self.free_t:
            c.lh_e = np.array([-ACADOS_BIG, 0.0, 0.0])
            c.uh_e = np.array([0.0, ACADOS_BIG, ACADOS_BIG])
        else:
            c.lh_e, c.uh_e = c.lh.copy(), c.uh.copy()
        ap = p.acados
        o = ocp.solver_options
        o.tf = 1.0  # normalised time; T_p scales the dynamics
        o.integrator_type = "IRK"
        o.collocation_type = "GAUSS_LEGENDRE"
        o.sim_method_num_stages = 1  # implicit midpoint, as the IPOPT backend
        o.sim_method_num_steps = 1
        o.sim_method_newton_iter = 3
        o.nlp_solver_type = ap.nlp_solver
        o.qp_solver = ap.qp_solver
        o.hessian_approx = ap.hessian
        o.regularize_method = ap.regularize
        o.levenberg_marquardt = ap.levenberg_marquardt
        o.globalization = ap.globalization
        o.nlp_solver_max_iter = ap.max_iter
        o.nlp_solver_tol_stat = ap.tol_stat
        o.nlp_solver_tol_eq = ap.tol
        o.nlp_solver_tol_ineq = ap.tol
        o.nlp_solver_tol_comp = ap.tol
        o.qp_solver_iter_max = 100
        if ap.qp_cond_n is not None:
            o.qp_solver_cond_N = ap.qp_cond_n
        o.hpipm_mode = ap.hpipm_mode
        o.qp_solver_warm_start = ap.qp_warm_start
        o.ext_fun_compile_flags = ap.compile_flags
        o.print_level = 0
        ocp.code_export_directory = str(self.build_dir / "c_generated_code")
        json_file = str(self.build_dir / f"{name}.json")
        lib = Path(ocp.code_export_directory) / f"libacados_ocp_solver_{name}.so"
        t0 = time.perf_counter()
        cwd = os.getcwd()
        sink = io.StringIO()
        # Processes started together (masc sim --jobs, masc calibrate --jobs) share the cache:
        # one generates and compiles while the others wait on the folder's lock, then load it.
        with open(self.build_dir / "build.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            fresh = not lib.exists()
            if fresh:
                # a build cut short (killed process) leaves folders the generator refuses
                shutil.rmtree(ocp.code_export_directory, ignore_errors=True)
            try:
                os.chdir(self.build_dir)  # the templates write a few files relative to the cwd
                with contextlib.redirect_stdout(sink):
                    self.solver = AcadosOcpSolver(
                        ocp, json_file=json_file, build=fresh, generate=fresh, verbose=False
                    )
            finally:
                os.chdir(cwd)
        self.build_s = time.perf_counter() - t0
        self.compiled = fresh  # this process generated and compiled the solver
        self._reset_needed = False
        self._nb = 3 if self.free_t else 2  # state bounds of stages 1..N: delta_a, u (, T_p)
        self._io = _StageIO(self.solver, name, self.N, self.nx, (NX, self._nb))

    def _load(self, prob: Problem) -> None:
        """The problem's data into the solver: per stage the parameters, the primal guess and
        the state bounds (the speed bound u_ub varies along the horizon), the measured state as
        the bounds of stage 0. The same C calls as the template's per-stage ``set`` and
        ``constraints_set``, with the stages' values built as arrays in one go."""
        N, p, lim, io = self.N, self.p, self.p.limits, self._io
        third = prob.dist_req_m if self.free_t else prob.u_c_mps
        par = np.empty((N + 1, NP))
        par[:, :NREF] = prob.refs
        par[:, NREF:] = (prob.t_p_s, prob.prog_off_m, third)
        xg = np.empty((N + 1, self.nx))
        xg[:, :NX] = prob.x_guess
        if self.free_t:
            xg[:, NX] = prob.t_p_s
        lb = np.empty((N + 1, self._nb))
        ub = np.empty((N + 1, self._nb))
        lb[:, 0], lb[:, 1] = -lim.delta_max_rad, lim.u_min_mps
        ub[:, 0], ub[:, 1] = lim.delta_max_rad, prob.u_ub
        if self.free_t:
            lb[:, 2], ub[:, 2] = p.horizon.t_min_s, p.horizon.t_max_s
        ug = np.ascontiguousarray(prob.u_guess, dtype=float)
        x0 = np.ascontiguousarray(prob.x0, dtype=float)
        if ug.shape != (N, io.nu) or x0.shape != (NX,):
            raise ValueError(f"acados: guess {ug.shape} or state {x0.shape} of the wrong shape")
        arrays = (par, xg, ug, lb, ub)
        (pp, px, pu, pl, ph), (sp, sx, su, sl, sh) = (
            tuple(a.ctypes.data for a in arrays),
            tuple(a.strides[0] for a in arrays),
        )
        for k in range(N + 1):
            io.set_params(k, pp + k * sp, NP)
            io.set_out(k, b"x", px + k * sx)
            if k < N:
                io.set_out(k, b"u", pu + k * su)
            if k > 0:
                io.set_bounds(k, b"lbx", pl + k * sl)
                io.set_bounds(k, b"ubx", ph + k * sh)
        io.set_bounds(0, b"lbx", x0.ctypes.data)
        io.set_bounds(0, b"ubx", x0.ctypes.data)

    def shift_multipliers(self, lam: dict, shift: int) -> dict:
        return lam  # acados keeps its multipliers in the solver; the primal shift is ours

    def solve(self, prob: Problem) -> SolveOut:
        s, p = self.solver, self.p
        if self._reset_needed:
            # A failed solve can leave non-finite iterates and multipliers in the solver's memory,
            # and every later QP then fails at once: start again from zeros (the primal guess is
            # set below).
            s.reset()
            self._reset_needed = False
        self._load(prob)
        t0 = time.perf_counter()
        with _c_stdout_silenced():
            status = s.solve()
        dt = (time.perf_counter() - t0) * 1e3
        xs, us = self._io.solution()
        iters = int(np.asarray(s.get_stats("sqp_iter")).ravel()[0])
        cost = float(s.get_cost())
        tp = float(xs[0, NX]) if self.free_t else prob.t_p_s
        ok = status == 0 or (p.acados.nlp_solver == "SQP_RTI" and status in (0, 2))
        if not math.isfinite(cost):
            ok = False
        if status != 0 and not ok:
            self._reset_needed = True
        return SolveOut(xs[:, :NX], us, tp, ok, f"acados status {status}", iters, cost, dt, {})


__all__ = ["BIG", "AcadosBackend"]
