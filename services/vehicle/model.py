"""14-DoF vehicle model of a notional HMMWV, compiled with numba.

Degrees of freedom (docs/vehicle.md gives the equations):

* sprung body: x, y, yaw (planar, whole-vehicle mass), z (heave), roll, pitch (sprung mass);
* four wheel spins;
* four unsprung vertical travels.

State vector (index constants below): positions and velocities of all 14 DoF plus the road-wheel
steering angle (first-order actuator lag). Frames: ISO 8855 (x forward, y left, z up); roll positive
= right side down, pitch positive = nose down, yaw positive = to the left. Wheels are numbered
0 front-left, 1 front-right, 2 rear-left, 3 rear-right.

Integration: semi-implicit (symplectic) Euler at 1 kHz; the wheel-spin mode, stiff at low speed,
is advanced linearly implicitly (the tyre's local slip stiffness is the Jacobian), so it stays
stable at any speed. :func:`advance` runs ``n`` substeps in one compiled call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import VehicleParams

# --- state indices --------------------------------------------------------------------------
X, Y, PSI, U, V, R, ZS, WS, PHI, PHID, THETA, THETAD = range(12)
ZU0 = 12  # 12..15 unsprung vertical displacement from static equilibrium
WU0 = 16  # 16..19 unsprung vertical velocity
OM0 = 20  # 20..23 wheel spin rate
DELTA = 24  # road-wheel steering angle
N_STATE = 25

# --- output indices (written by advance) ----------------------------------------------------
O_FZ0 = 0  # 0..3 tyre loads at the end of the call
O_FZMIN0 = 4  # 4..7 smallest tyre load during the call
O_AX = 8  # longitudinal acceleration (sum Fx / m), body frame
O_AY = 9  # lateral acceleration (sum Fy / m)
O_FX0 = 10  # 10..13 longitudinal tyre forces (wheel frame)
O_FY0 = 14  # 14..17 lateral tyre forces (wheel frame)
N_OUT = 18

# --- parameter array indices ----------------------------------------------------------------
_NAMES = [
    *("M", "MS", "MU", "IZZ", "IXX", "IYY", "LA", "LB", "XS", "HSR", "HSP", "HU", "TW"),
    *("KF", "KR", "CF", "CR", "KT", "CT", "R0", "G", "IW", "VEPS"),
    *("FZ0", "PCY1", "PDY1", "PDY2", "PEY1", "PEY2", "PEY3", "PKY1", "PKY2"),
    *("PHY1", "PHY2", "PVY1", "PVY2"),
    *("PCX1", "PDX1", "PDX2", "PEX1", "PEX2", "PEX3", "PEX4", "PKX1", "PKX2", "PKX3"),
    *("RBX1", "RBX2", "RCX1", "REX1", "REX2", "RHX1", "RBY1", "RBY2", "RBY3", "RCY1"),
    *("REY1", "REY2", "RHY1", "RHY2", "RRC", "TAU", "DMAX", "F0F", "F0R", "D0F", "D0R"),
]
(
    _M, _MS, _MU, _IZZ, _IXX, _IYY, _LA, _LB, _XS, _HSR, _HSP, _HU, _TW, _KF, _KR, _CF, _CR,
    _KT, _CT, _R0, _G, _IW, _VEPS,
    _FZ0, _PCY1, _PDY1, _PDY2, _PEY1, _PEY2, _PEY3, _PKY1, _PKY2, _PHY1, _PHY2, _PVY1, _PVY2,
    _PCX1, _PDX1, _PDX2, _PEX1, _PEX2, _PEX3, _PEX4, _PKX1, _PKX2, _PKX3,
    _RBX1, _RBX2, _RCX1, _REX1, _REX2, _RHX1, _RBY1, _RBY2, _RBY3, _RCY1, _REY1, _REY2, _RHY1,
    _RHY2, _RRC, _TAU, _DMAX, _F0F, _F0R, _D0F, _D0R,
) = range(len(_NAMES))  # fmt: skip
N_PARAM = len(_NAMES)

#: Rolling resistance fades in over this contact speed (m/s), tanh-smoothed around standstill.
RR_SMOOTH_MPS = 0.1


def static_layout(p: VehicleParams) -> dict[str, float]:
    """Masses, sprung-CoG position and static loads derived from the parameters."""
    b, s, t = p.body, p.suspension, p.tyre
    m, mu, g = b.mass_kg, s.unsprung_mass_kg, b.gravity_mps2
    la, lb = b.cog_to_front_axle_m, b.cog_to_rear_axle_m
    wb = la + lb
    ms = m - 4.0 * mu
    # Sprung CoG x relative to the whole-vehicle CoG: m*0 = ms*xs + 2 mu la - 2 mu lb.
    xs = -2.0 * mu * (la - lb) / ms
    hu = t.radius_m  # unsprung masses at the wheel centres
    hs = (m * b.cog_height_m - 4.0 * mu * hu) / ms
    # Static spring forces per corner: moment balance of the sprung mass about its CoG.
    f0f = ms * g * (lb + xs) / (2.0 * wb)
    f0r = ms * g * (la - xs) / (2.0 * wb)
    fz_f = f0f + mu * g
    fz_r = f0r + mu * g
    return {
        "ms": ms,
        "xs": xs,
        "hs": hs,
        "hu": hu,
        "f0f": f0f,
        "f0r": f0r,
        "fz_front_n": fz_f,
        "fz_rear_n": fz_r,
        "d0f": fz_f / t.vertical_stiffness_npm,
        "d0r": fz_r / t.vertical_stiffness_npm,
    }


def pack_params(p: VehicleParams) -> np.ndarray:
    """Flatten the parameters into the float64 array the compiled code reads."""
    lay = static_layout(p)
    b, s, t, d, st = p.body, p.suspension, p.tyre, p.driveline, p.steering
    vals = {
        "M": b.mass_kg,
        "MS": lay["ms"],
        "MU": s.unsprung_mass_kg,
        "IZZ": b.yaw_inertia_kgm2,
        "IXX": b.sprung_roll_inertia_kgm2,
        "IYY": b.sprung_pitch_inertia_kgm2,
        "LA": b.cog_to_front_axle_m,
        "LB": b.cog_to_rear_axle_m,
        "XS": lay["xs"],
        "HSR": lay["hs"] - b.roll_axis_height_m,
        "HSP": lay["hs"] - b.pitch_axis_height_m,
        "HU": lay["hu"],
        "TW": b.track_width_m,
        "KF": s.spring_front_npm,
        "KR": s.spring_rear_npm,
        "CF": s.damper_front_nspm,
        "CR": s.damper_rear_nspm,
        "KT": t.vertical_stiffness_npm,
        "CT": t.vertical_damping_nspm,
        "R0": t.radius_m,
        "G": b.gravity_mps2,
        "IW": d.wheel_spin_inertia_kgm2,
        "VEPS": t.slip_speed_floor_mps,
        "FZ0": t.FZ0_n,
        "RRC": t.rolling_resistance,
        "TAU": st.lag_s,
        "DMAX": st.road_wheel_max_rad,
        "F0F": lay["f0f"],
        "F0R": lay["f0r"],
        "D0F": lay["d0f"],
        "D0R": lay["d0r"],
    }
    for name in _NAMES:
        if name not in vals:
            vals[name] = getattr(t, name)
    arr = np.array([float(vals[n]) for n in _NAMES], dtype=np.float64)
    if arr.shape[0] != N_PARAM or not np.all(np.isfinite(arr)):
        raise ValueError("vehicle parameters: non-finite value")
    return arr


def initial_state(p: VehicleParams, x: float, y: float, yaw: float, speed: float) -> np.ndarray:
    """Static equilibrium on flat ground, moving straight at `speed` with rolling wheels."""
    st = np.zeros(N_STATE)
    st[X], st[Y], st[PSI], st[U] = x, y, yaw, speed
    st[OM0 : OM0 + 4] = speed / p.tyre.radius_m
    return st


# --- tyre (Pacejka 2002 / MF 5.2 without camber and turn slip) ------------------------------


@njit(cache=True)
def _mf(b, c, e, x):
    """Magic formula core: sin(C atan(Bx - E(Bx - atan Bx))) without the D factor."""
    bx = b * x
    return math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@njit(cache=True)
def _weight(b, c, e, x, sh):
    """Combined-slip weighting function G = cos(C atan(B xs - E ...)) / cos(... at the shift)."""
    xs = x + sh
    bxs = b * xs
    bsh = b * sh
    num = math.cos(c * math.atan(bxs - e * (bxs - math.atan(bxs))))
    den = math.cos(c * math.atan(bsh - e * (bsh - math.atan(bsh))))
    g = num / den
    return min(max(g, 0.0), 1.0)


@njit(cache=True)
def _fy_pure(fz, alpha, prm):
    """Pure lateral force of a left-side tyre; alpha = atan(v_y,wheel / |v_x,wheel|)."""
    dfz = (fz - prm[_FZ0]) / prm[_FZ0]
    c = prm[_PCY1]
    d = (prm[_PDY1] + prm[_PDY2] * dfz) * fz
    k = prm[_PKY1] * prm[_FZ0] * math.sin(2.0 * math.atan(fz / (prm[_PKY2] * prm[_FZ0])))
    b = k / (c * d + 1e-9) if d > 0.0 else 0.0
    sh = prm[_PHY1] + prm[_PHY2] * dfz
    sv = fz * (prm[_PVY1] + prm[_PVY2] * dfz)
    ay = alpha + sh
    sgn = 1.0 if ay >= 0.0 else -1.0
    e = min((prm[_PEY1] + prm[_PEY2] * dfz) * (1.0 - prm[_PEY3] * sgn), 1.0)
    return d * _mf(b, c, e, ay) + sv


@njit(cache=True)
def _fx_pure(fz, kappa, prm):
    """Pure longitudinal force; kappa = (omega R - v_x,wheel) / max(|v_x,wheel|, floor)."""
    dfz = (fz - prm[_FZ0]) / prm[_FZ0]
    c = prm[_PCX1]
    d = (prm[_PDX1] + prm[_PDX2] * dfz) * fz
    k = fz * (prm[_PKX1] + prm[_PKX2] * dfz) * math.exp(prm[_PKX3] * dfz)
    b = k / (c * d + 1e-9) if d > 0.0 else 0.0
    sgn = 1.0 if kappa >= 0.0 else -1.0
    ex = prm[_PEX1] + prm[_PEX2] * dfz + prm[_PEX3] * dfz * dfz
    e = min(ex * (1.0 - prm[_PEX4] * sgn), 1.0)
    return d * _mf(b, c, e, kappa)


@njit(cache=True)
def _fx_comb(fz, alpha, kappa, prm):
    """Longitudinal force under combined slip: Fx0(kappa) * Gx_alpha(alpha, kappa)."""
    dfz = (fz - prm[_FZ0]) / prm[_FZ0]
    b = prm[_RBX1] * math.cos(math.atan(prm[_RBX2] * kappa))
    e = min(prm[_REX1] + prm[_REX2] * dfz, 1.0)
    return _fx_pure(fz, kappa, prm) * _weight(b, prm[_RCX1], e, alpha, prm[_RHX1])


@njit(cache=True)
def _fy_comb(fz, alpha, kappa, prm):
    """Lateral force under combined slip: Fy0(alpha) * Gy_kappa(alpha, kappa)."""
    dfz = (fz - prm[_FZ0]) / prm[_FZ0]
    b = prm[_RBY1] * math.cos(math.atan(prm[_RBY2] * (alpha - prm[_RBY3])))
    e = min(prm[_REY1] + prm[_REY2] * dfz, 1.0)
    sh = prm[_RHY1] + prm[_RHY2] * dfz
    return _fy_pure(fz, alpha, prm) * _weight(b, prm[_RCY1], e, kappa, sh)


# --- the substep loop ------------------------------------------------------------------------


@njit(cache=True)
def advance(y, delta_cmd, t_drive, t_brake, prm, n, dt, out):
    """Advance the state `y` in place by `n` substeps of `dt` s.

    delta_cmd: commanded road-wheel angle (rad); t_drive: signed drive torque per wheel (Nm);
    t_brake: brake torque capacity per wheel (Nm, >= 0). Writes tyre loads and accelerations to
    `out`. Returns False (and leaves `y` partly advanced) if the state or the outputs became
    non-finite.
    """
    fz = np.zeros(4)
    fs = np.zeros(4)
    fxw = np.zeros(4)
    fyw = np.zeros(4)
    slope = np.zeros(4)
    den = np.zeros(4)
    for i in range(4):
        out[O_FZMIN0 + i] = 1e12
    ax = 0.0
    ay = 0.0
    dmax = prm[_DMAX]
    lag = 1.0 - math.exp(-dt / prm[_TAU])
    dcmd = min(max(delta_cmd, -dmax), dmax)
    ms = prm[_MS]
    mu = prm[_MU]
    g = prm[_G]
    r0 = prm[_R0]
    wb = prm[_LA] + prm[_LB]
    for _ in range(n):
        u = y[U]
        v = y[V]
        r = y[R]
        phi = y[PHI]
        theta = y[THETA]
        sphi = math.sin(phi)
        cphi = math.cos(phi)
        sth = math.sin(theta)
        cth = math.cos(theta)
        # Steering actuator: exact discretisation of the first-order lag.
        delta = y[DELTA] + (dcmd - y[DELTA]) * lag
        delta = min(max(delta, -dmax), dmax)
        y[DELTA] = delta
        cd = math.cos(delta)
        sd = math.sin(delta)

        # Suspension and tyre vertical forces (Eq. V1, V2 in docs/vehicle.md).
        for i in range(4):
            front = i < 2
            side = 1.0 if i % 2 == 0 else -1.0
            xb = (prm[_LA] if front else -prm[_LB]) - prm[_XS]
            ysp = side * 0.5 * prm[_TW]
            zb = y[ZS] - xb * sth + ysp * sphi
            wbv = y[WS] - xb * y[THETAD] * cth + ysp * y[PHID] * cphi
            k = prm[_KF] if front else prm[_KR]
            c = prm[_CF] if front else prm[_CR]
            f0 = prm[_F0F] if front else prm[_F0R]
            fs[i] = f0 + k * (y[ZU0 + i] - zb) + c * (y[WU0 + i] - wbv)
            defl = (prm[_D0F] if front else prm[_D0R]) - y[ZU0 + i]
            if defl > 0.0:
                fz[i] = max(prm[_KT] * defl - prm[_CT] * y[WU0 + i], 0.0)
            else:
                fz[i] = 0.0
            if fz[i] < out[O_FZMIN0 + i]:
                out[O_FZMIN0 + i] = fz[i]

        # Tyre forces (Eq. T1-T6): contact-point velocities in the wheel frame, slips, forces.
        sfx = 0.0
        sfy = 0.0
        mz = 0.0
        for i in range(4):
            front = i < 2
            side = 1.0 if i % 2 == 0 else -1.0
            xi = prm[_LA] if front else -prm[_LB]
            yi = side * 0.5 * prm[_TW]
            vxc = u - r * yi
            vyc = v + r * xi
            if front:
                vxw = vxc * cd + vyc * sd
                vyw = -vxc * sd + vyc * cd
            else:
                vxw = vxc
                vyw = vyc
            dn = max(abs(vxw), prm[_VEPS])
            den[i] = dn
            alpha = math.atan(vyw / dn)
            kappa = (y[OM0 + i] * r0 - vxw) / dn
            # Right-side tyres are the mirror image of the measured (left) tyre.
            am = alpha if side > 0.0 else -alpha
            fx = _fx_comb(fz[i], am, kappa, prm)
            fy = _fy_comb(fz[i], am, kappa, prm)
            if side < 0.0:
                fy = -fy
            # Local slip stiffness dFx/dkappa for the implicit wheel-spin update.
            h = 1e-4
            sl = (_fx_comb(fz[i], am, kappa + h, prm) - fx) / h
            slope[i] = max(sl, 0.0)
            fxw[i] = fx
            fyw[i] = fy
            if front:
                fxb = fx * cd - fy * sd
                fyb = fx * sd + fy * cd
            else:
                fxb = fx
                fyb = fy
            sfx += fxb
            sfy += fyb
            mz += xi * fyb - yi * fxb

        # Planar motion of the whole vehicle (Eq. B1-B3).
        ax = sfx / prm[_M]
        ay = sfy / prm[_M]
        du = ax + v * r
        dv = ay - u * r
        dr = mz / prm[_IZZ]

        # Sprung body heave, roll, pitch (Eq. B4-B6).
        sum_fs = 0.0
        m_roll = 0.0
        m_pitch = 0.0
        for i in range(4):
            front = i < 2
            side = 1.0 if i % 2 == 0 else -1.0
            xb = (prm[_LA] if front else -prm[_LB]) - prm[_XS]
            sum_fs += fs[i]
            m_roll += side * 0.5 * prm[_TW] * fs[i]
            m_pitch -= xb * fs[i]
        dws = (sum_fs - ms * g) / ms
        dp = (ms * prm[_HSR] * (ay * cphi + g * sphi) + m_roll) / prm[_IXX]
        dq = (-ms * prm[_HSP] * ax * cth + ms * g * prm[_HSP] * sth + m_pitch) / prm[_IYY]

        # Unsprung vertical motion (Eq. V3) with the unsprung masses' own load transfer.
        lat_u = 2.0 * mu * ay * prm[_HU] / prm[_TW]
        lon_u = 2.0 * mu * ax * prm[_HU] / wb
        for i in range(4):
            front = i < 2
            side = 1.0 if i % 2 == 0 else -1.0
            dfz_u = -side * lat_u + (-lon_u if front else lon_u)
            dwu = (fz[i] - fs[i] - mu * g - dfz_u) / mu
            y[WU0 + i] += dt * dwu
            y[ZU0 + i] += dt * y[WU0 + i]

        # Wheel spin (Eq. W1), linearly implicit in omega and in the wheel's own travel speed
        # (whose change this substep is already known); brakes as Coulomb friction.
        for i in range(4):
            front = i < 2
            side = 1.0 if i % 2 == 0 else -1.0
            xi = prm[_LA] if front else -prm[_LB]
            yi = side * 0.5 * prm[_TW]
            dvxc = dt * (du - dr * yi)
            dvyc = dt * (dv + dr * xi)
            dvxw = dvxc * cd + dvyc * sd if front else dvxc
            om = y[OM0 + i]
            t_rr = prm[_RRC] * fz[i] * r0 * math.tanh(om * r0 / RR_SMOOTH_MPS)
            jac = r0 * r0 * slope[i] / (prm[_IW] * den[i])
            f = (t_drive[i] - r0 * fxw[i] - t_rr) / prm[_IW]
            scale = 1.0 / (1.0 + dt * jac)
            om_new = om + dt * (f + jac * dvxw / r0) * scale
            db = dt * t_brake[i] / prm[_IW] * scale
            if abs(om_new) <= db:
                om_new = 0.0
            elif om_new > 0.0:
                om_new -= db
            else:
                om_new += db
            y[OM0 + i] = om_new

        # Semi-implicit Euler: velocities first, then positions with the new velocities.
        y[U] = u + dt * du
        y[V] = v + dt * dv
        y[R] = r + dt * dr
        y[WS] += dt * dws
        y[PHID] += dt * dp
        y[THETAD] += dt * dq
        cpsi = math.cos(y[PSI])
        spsi = math.sin(y[PSI])
        y[X] += dt * (y[U] * cpsi - y[V] * spsi)
        y[Y] += dt * (y[U] * spsi + y[V] * cpsi)
        y[PSI] += dt * y[R]
        y[ZS] += dt * y[WS]
        y[PHI] += dt * y[PHID]
        y[THETA] += dt * y[THETAD]

    for i in range(4):
        out[O_FZ0 + i] = fz[i]
        out[O_FX0 + i] = fxw[i]
        out[O_FY0 + i] = fyw[i]
    out[O_AX] = ax
    out[O_AY] = ay
    return bool(np.all(np.isfinite(y)) and np.all(np.isfinite(out)))


@njit(cache=True)
def tyre_forces(fz, alpha, kappa, left, prm):
    """(Fx, Fy) of one tyre in the wheel frame, as the plant computes them (for tests and docs)."""
    am = alpha if left else -alpha
    fx = _fx_comb(fz, am, kappa, prm)
    fy = _fy_comb(fz, am, kappa, prm)
    return fx, (fy if left else -fy)


def warm_up(P: np.ndarray) -> None:
    """Compile (or load from the numba cache) the plant functions."""
    y = np.zeros(N_STATE)
    out = np.zeros(N_OUT)
    z4 = np.zeros(4)
    advance(y, 0.0, z4, z4, P, 1, 1e-3, out)
    tyre_forces(1000.0, 0.0, 0.0, True, P)
