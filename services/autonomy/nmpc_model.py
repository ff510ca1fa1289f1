"""The NMPC's parameters and its 3-DoF vehicle model as CasADi expressions (spec section 3).

State ``x = [x, y, psi, v, r, delta, u, a_x, delta_a, delta']`` (track frame; m, m, rad, m/s,
rad/s, rad, m/s, m/s^2, rad, rad/s), control ``[gamma, J_x]`` (rate of the commanded steering
angle rad/s, longitudinal jerk m/s^3). ``delta`` is the road-wheel angle the tyres see,
``delta_a`` the angle the plan commands: between them sits the steering servo of the testbed (the
arbiter's PID, the force-feedback wheel, the vehicle's steering actuator), modelled as a
second-order lag (``servo_dynamics``, identified by ``servo_id``). With ``servo.model: none``
the tyres see the command at once (``delta = delta_a``, the 3-DoF model of spec section 3 as
printed). The same expressions serve
the IPOPT backend, the acados backend and the plant of the benchmark and the closed-loop checks, so
all three integrate exactly one model.
"""

from __future__ import annotations

from typing import Annotated, Literal

import casadi as ca
import numpy as np
from pydantic import ConfigDict, Field, model_validator

from masc.runtime.config import Params, load_params

NX, NU = 10, 2
IX, IY, IPSI, IV, IR, IDELTA, IU, IAX, IDA, IDD = range(NX)
CostName = Literal["exp1", "exp2", "exp3-5"]
COSTS: tuple[str, ...] = ("exp1", "exp2", "exp3-5")

Pos = Annotated[float, Field(gt=0.0)]


class VehicleP(Params):
    m_kg: Pos
    izz_kgm2: Pos
    la_m: Pos
    lb_m: Pos
    fzf0_n: Pos
    fzr0_n: Pos
    kzx_kg: float
    kzyr_kg: float


class TyreP(Params):
    model: Literal["pacejka", "linear"]
    fz0_n: Pos
    pcy1: float
    pdy1: float
    pdy2: float
    pey1: float
    pey2: float
    pey3: float
    pky1: float
    pky2: float
    phy1: float
    phy2: float
    pvy1: float
    pvy2: float
    caf_n_per_rad: float
    car_n_per_rad: float
    slip_speed_eps_mps: Pos
    sign_eps_rad: Pos


class LimitsP(Params):
    delta_max_rad: Pos
    gamma_max_radps: Pos
    jerk_max_mps3: Pos
    u_min_mps: Annotated[float, Field(ge=0.0)]
    u_max_mps: Pos
    ax_max_coef: Annotated[list[float], Field(min_length=4, max_length=4)]
    ax_min_coef: Annotated[list[float], Field(min_length=4, max_length=4)]


class SoftLoadP(Params):
    fz_min_n: float
    fz_off_n: Pos

    @property
    def a_n(self) -> float:
        return self.fz_min_n + 3.0 * self.fz_off_n

    @property
    def b_n(self) -> float:
        return self.fz_off_n


class HorizonP(Params):
    mode: Literal["distance", "time"]
    distance_m: Pos
    speed_floor_mps: Pos
    t_min_s: Pos
    t_max_s: Pos
    time_s: Pos
    n_intervals: Annotated[int, Field(ge=5, le=400)]
    rk4_substeps: Annotated[int, Field(ge=1, le=20)]
    refine_along_m: Pos
    refine_max: Annotated[int, Field(ge=0, le=5)]


class Exp1W(Params):
    w1: float
    w2: float
    w3: float
    w4: float
    w5: float


class Exp2W(Params):
    w1: float
    w2: float
    w3: float
    speed_mps: Pos
    speed_weight: Annotated[float, Field(ge=0.0)]
    jerk_weight: Annotated[float, Field(ge=0.0)]


class WeightsP(Params):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, populate_by_name=True)
    exp1: Exp1W
    exp2: Exp2W
    exp3_5: Exp1W = Field(alias="exp3-5")


class IpoptP(Params):
    max_iter: Annotated[int, Field(ge=1)]
    tol: Pos
    acceptable_tol: Pos
    mu_init_warm: Pos
    warm_start_multipliers: bool
    jit: bool
    jit_flags: str


class AcadosP(Params):
    cache_dir: str | None
    nlp_solver: Literal["SQP", "SQP_RTI"]
    qp_solver: str
    hessian: Literal["EXACT", "GAUSS_NEWTON"]
    regularize: str
    max_iter: Annotated[int, Field(ge=1)]
    tol_stat: Pos
    tol: Pos
    levenberg_marquardt: Annotated[float, Field(ge=0.0)]
    globalization: Literal["FIXED_STEP", "MERIT_BACKTRACKING"]
    #: partial condensing: the QP's N stages condensed into this many blocks (None: N, none)
    qp_cond_n: Annotated[int, Field(ge=1)] | None
    hpipm_mode: Literal["BALANCE", "SPEED", "SPEED_ABS", "ROBUST"]
    #: HPIPM warm start: 0 cold, 1 primal iterate, 2 primal and dual
    qp_warm_start: Annotated[int, Field(ge=0, le=2)]
    #: C flags of the generated solver (the CFLAGS of its Makefile: the model, cost and
    #: constraint functions and the solver file); options only, never a shell word of their own
    compile_flags: Annotated[str, Field(pattern=r"^-[A-Za-z0-9=_.+-]+( -[A-Za-z0-9=_.+-]+)*$")]


class ServoP(Params):
    model: Literal["second-order", "none"]
    wn_radps: Pos
    zeta: Pos


class RecedingParams(Params):
    control_horizon_s: Pos
    replan_period_s: Annotated[float, Field(ge=0.0)]
    latency_mode: Literal["emulated", "threaded"]
    latency_source: Literal["fixed", "samples", "measured"]
    latency_s: Annotated[float, Field(ge=0.0)]
    latency_samples_s: Annotated[list[Annotated[float, Field(ge=0.0)]], Field(min_length=1)]
    latency_seed: int
    timeout_s: Pos
    safe_stop_ax_mps2: Annotated[float, Field(lt=0.0)]
    safe_stop_hold_s: Annotated[float, Field(ge=0.0)]


class NmpcParams(Params):
    backend: Literal["ipopt", "acados"]
    cost: CostName
    vehicle: VehicleP
    tyre: TyreP
    servo: ServoP
    limits: LimitsP
    soft_load: SoftLoadP
    horizon: HorizonP
    weights: WeightsP
    plan_dt_s: Pos
    timeout_s: Pos
    ipopt: IpoptP
    acados: AcadosP
    receding: RecedingParams

    @model_validator(mode="after")
    def _condensing_within_the_horizon(self) -> NmpcParams:
        n, cond = self.horizon.n_intervals, self.acados.qp_cond_n
        if cond is not None and cond > n:
            raise ValueError(
                f"acados.qp_cond_n {cond}: at most horizon.n_intervals ({n}) blocks "
                "(or null for no condensing)"
            )
        return self


def load_nmpc_params(overrides: dict | None = None) -> NmpcParams:
    return load_params("nmpc", NmpcParams, overrides)


# --- model -------------------------------------------------------------------------------------


def poly3(c: list[float], u):
    """c3 u^3 + c2 u^2 + c1 u + c0 (the published a_x bounds, Eq. 2.3)."""
    return ((c[0] * u + c[1]) * u + c[2]) * u + c[3]


def pacejka_fy(alpha, fz, t: TyreP):
    """Magic-Formula pure lateral force of one axle at load fz, with the published coefficients."""
    dfz = (fz - t.fz0_n) / t.fz0_n
    ay = alpha + t.phy1 + t.phy2 * dfz
    svy = fz * (t.pvy1 + t.pvy2 * dfz)
    dy = (t.pdy1 + t.pdy2 * dfz) * fz
    sgn = ay / ca.sqrt(ay * ay + t.sign_eps_rad**2)
    ey = (t.pey1 + t.pey2 * dfz) * (1.0 - t.pey3 * sgn)
    ky = t.pky1 * t.fz0_n * ca.sin(2.0 * ca.atan(fz / (t.pky2 * t.fz0_n)))
    by = ky / (t.pcy1 * dy)
    return dy * ca.sin(t.pcy1 * ca.atan(by * ay - ey * (by * ay - ca.atan(by * ay)))) + svy


def tyre_forces(x, p: NmpcParams):
    """(F_yf, F_yr) of the bicycle model; slip angles with the negative-stiffness convention."""
    vp, t = p.vehicle, p.tyre
    v, r, delta, u, ax = x[IV], x[IR], x[IDELTA], x[IU], x[IAX]
    ue = ca.sqrt(u * u + t.slip_speed_eps_mps**2)
    alpha_f = ca.atan((v + vp.la_m * r) / ue) - delta
    alpha_r = ca.atan((v - vp.lb_m * r) / ue)
    if t.model == "linear":
        return t.caf_n_per_rad * alpha_f, t.car_n_per_rad * alpha_r
    dfx = vp.kzx_kg * (ax - v * r)  # longitudinal load transfer, front -> rear
    return pacejka_fy(alpha_f, vp.fzf0_n - dfx, t), pacejka_fy(alpha_r, vp.fzr0_n + dfx, t)


def rear_loads(x, fyf, fyr, p: NmpcParams):
    """F_z,rl and F_z,rr as published: 0.5 (FzR0 + KZX (a_x - v r)) -/+ KZYR (F_yf + F_yr) / m."""
    vp = p.vehicle
    base = 0.5 * (vp.fzr0_n + vp.kzx_kg * (x[IAX] - x[IV] * x[IR]))
    lat = vp.kzyr_kg * (fyf + fyr) / vp.m_kg
    return base - lat, base + lat


def servo_dynamics(x, uc, p: NmpcParams):
    """(delta', delta'', delta_a') of the steering servo.

    ``second-order``: delta'' = wn^2 (delta_a - delta) - 2 zeta wn delta' (the identified
    response of PID + wheel + steering actuator to the plan's angle, ``servo_id``);
    ``none``: delta' = delta_a' = gamma (the printed model: the plan's angle acts at once)."""
    gamma = uc[0]
    if p.servo.model == "none":
        return gamma, 0.0 * x[IDD], gamma
    wn, z = p.servo.wn_radps, p.servo.zeta
    dd = x[IDD]
    return dd, wn * wn * (x[IDA] - x[IDELTA]) - 2.0 * z * wn * dd, gamma


def dynamics(x, uc, p: NmpcParams):
    """dx/dt of the published 3-DoF model (spec section 3, kinematics as printed), with the
    steering servo between the commanded and the actual road-wheel angle."""
    vp = p.vehicle
    psi, v, r, u, ax = x[IPSI], x[IV], x[IR], x[IU], x[IAX]
    fyf, fyr = tyre_forces(x, p)
    d_rate, d_acc, da_rate = servo_dynamics(x, uc, p)
    return ca.vertcat(
        u * ca.cos(psi) - (v + vp.la_m * r) * ca.sin(psi),
        u * ca.sin(psi) + (v + vp.la_m * r) * ca.cos(psi),
        r,
        (fyf + fyr) / vp.m_kg - r * u,
        (vp.la_m * fyf - vp.lb_m * fyr) / vp.izz_kgm2,
        d_rate,
        ax,
        uc[1],
        da_rate,
        d_acc,
    )


def soft_load_term(x, p: NmpcParams):
    """tanh((a - F_z,rl)/b) + tanh((a - F_z,rr)/b) (Eq. 3.3 / 3.5 / 4.1 soft tyre-load term)."""
    fyf, fyr = tyre_forces(x, p)
    rl, rr = rear_loads(x, fyf, fyr, p)
    a, b = p.soft_load.a_n, p.soft_load.b_n
    return ca.tanh((a - rl) / b) + ca.tanh((a - rr) / b)


def rk4(x, uc, h, p: NmpcParams, steps: int):
    """`steps` classic RK4 steps of length h/steps with the control held."""
    hs = h / steps
    for _ in range(steps):
        k1 = dynamics(x, uc, p)
        k2 = dynamics(x + 0.5 * hs * k1, uc, p)
        k3 = dynamics(x + 0.5 * hs * k2, uc, p)
        k4 = dynamics(x + hs * k3, uc, p)
        x = x + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def midpoint_residual(xk, xk1, uk, h, p: NmpcParams):
    """Implicit midpoint rule (Gauss-Legendre collocation with one point, order 2, A-stable):
    x_{k+1} - x_k - h f((x_k + x_{k+1}) / 2, u_k) = 0. The same discretisation as acados' IRK
    with one Gauss-Legendre stage; one model evaluation per interval, and no step-size limit from
    the stiff lateral dynamics near standstill."""
    return xk1 - xk - h * dynamics(0.5 * (xk + xk1), uk, p)


def lateral_error(x, ref):
    """Signed offset of the vehicle left of the local reference (Eq. 3.3 y_ref - y, sign aside).

    ``ref = [x_r, y_r, cos psi_r, sin psi_r, kappa_r]`` is the perceived centre line at the node's
    station. Second-order accurate in the along-track mismatch: distance to the osculating circle
    ``dn - kappa (dt^2 + dn^2) / 2``.
    """
    dx, dy = x[IX] - ref[0], x[IY] - ref[1]
    dt = ref[2] * dx + ref[3] * dy
    dn = -ref[3] * dx + ref[2] * dy
    return dn - 0.5 * ref[4] * (dt * dt + dn * dn)


def along_error(x, ref):
    """Along-track displacement of the vehicle past the reference point (m)."""
    return ref[2] * (x[IX] - ref[0]) + ref[3] * (x[IY] - ref[1])


class ModelFunctions:
    """Numeric CasADi functions of the model for plants, warm starts and diagnostics."""

    def __init__(self, p: NmpcParams, steps: int | None = None):
        x = ca.SX.sym("x", NX)
        uc = ca.SX.sym("u", NU)
        h = ca.SX.sym("h")
        n = steps if steps is not None else p.horizon.rk4_substeps
        self.step = ca.Function("step", [x, uc, h], [rk4(x, uc, h, p, n)])
        fyf, fyr = tyre_forces(x, p)
        rl, rr = rear_loads(x, fyf, fyr, p)
        self.loads = ca.Function("loads", [x], [ca.vertcat(rl, rr, fyf, fyr)])
        self.f = ca.Function("f", [x, uc], [dynamics(x, uc, p)])

    def integrate(self, x: np.ndarray, uc: np.ndarray, h: float) -> np.ndarray:
        return np.asarray(self.step(x, uc, h)).ravel()

    def rear_loads(self, x: np.ndarray) -> tuple[float, float]:
        out = np.asarray(self.loads(x)).ravel()
        return float(out[0]), float(out[1])


def ax_bounds(u: float, p: NmpcParams) -> tuple[float, float]:
    lim = p.limits
    return float(poly3(lim.ax_min_coef, u)), float(poly3(lim.ax_max_coef, u))
