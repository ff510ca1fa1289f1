"""The vehicle plant as a pure core: 14-DoF HMMWV, steering from the wheel, speed from the plan.

Each 10 ms step: road-wheel angle command from the hand-wheel angle (steering ratio, clamp);
speed reference from the autonomy plan (or a safe-stop ramp when the plan or the wheel is stale);
a PI speed controller gives drive/brake wheel torques within the spec's a_x bounds; the compiled
plant advances ten 1 ms substeps; then the state is projected on the track and events are raised.
Fallbacks and thresholds: docs/vehicle.md.
"""

from __future__ import annotations

import math

import numpy as np

import schemas
from masc.runtime.core import Core, Inputs, Output
from schemas import TOPICS, AutonomyPlan, VehicleEvent, VehicleState, WheelState
from world.track import Track, load_track

from . import model as vm
from .params import VehicleParams, load_vehicle_params


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _polyval(coeffs: list[float], x: float) -> float:
    acc = 0.0
    for c in coeffs:
        acc = acc * x + c
    return acc


class VehicleCore(Core):
    name = "vehicle"
    period_s = TOPICS["vehicle/state"].period_s  # the rate of its output (topic table)
    inputs = ("wheel/state", "autonomy/plan")
    outputs = ("vehicle/state", "vehicle/event")

    def __init__(
        self,
        cfg: schemas.TrialConfig,
        params: VehicleParams | None = None,
        track: Track | None = None,
    ) -> None:
        self.cfg = cfg
        self.params = params if params is not None else load_vehicle_params()
        self.track = (
            track if track is not None else load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
        )
        p = self.params
        self._prm = vm.pack_params(p)
        vm.warm_up(self._prm)
        self._dt = p.integration.step_s
        self._layout = vm.static_layout(p)
        x0, y0, psi0, _ = self.track.at(0.0)
        self._y = vm.initial_state(p, x0, y0, psi0, p.speed_control.initial_speed_mps)
        self._y_prev = self._y.copy()
        self._out = np.zeros(vm.N_OUT)
        self._out_prev = np.zeros(vm.N_OUT)
        self._out[vm.O_FZ0 : vm.O_FZ0 + 2] = self._layout["fz_front_n"]
        self._out[vm.O_FZ0 + 2 : vm.O_FZ0 + 4] = self._layout["fz_rear_n"]
        self._out[vm.O_FZMIN0 : vm.O_FZMIN0 + 4] = self._out[vm.O_FZ0 : vm.O_FZ0 + 4]
        self._t_drive = np.zeros(4)
        self._t_brake = np.zeros(4)
        # Steering command and speed-control memory.
        self._delta_cmd = 0.0
        self._integ = 0.0
        self._a_dem = 0.0
        self._stop_ref = p.speed_control.initial_speed_mps
        self._mode = "stop"
        self._plan_id: int | None = None
        self._plan_speed = np.zeros(1)
        # Time and trial bookkeeping.
        self._t_sim: float | None = None
        self._s = 0.0
        self._distance = 0.0
        self._started = False
        self._on_road = True
        self._liftoff = False
        self._two_wheel_s = 0.0
        self._rollover = False
        self._finished = False
        self._diverged = False
        self._hit: set[int] = set()
        self._obs_xy = np.array(self.track.obstacle_xy(), dtype=float).reshape(-1, 2)
        self._obs_s = np.array(self.track.obstacles_s, dtype=float)
        b = p.body
        # Footprint centred on the wheelbase midpoint (docs/vehicle.md).
        self._foot_dx = 0.5 * (b.cog_to_front_axle_m - b.cog_to_rear_axle_m)
        self._half_len = 0.5 * b.length_m
        self._half_wid = 0.5 * b.width_m

    # ----------------------------------------------------------------------------------------
    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the 25-element plant state (indices in services.vehicle.model)."""
        return self._y.copy()

    @property
    def speed_mode(self) -> str:
        """'plan' while following the autonomy's speed, 'stop' in the safe-stop fallback."""
        return self._mode

    @property
    def diverged(self) -> bool:
        return self._diverged

    def done(self) -> bool:
        return self._finished or self._rollover

    # ----------------------------------------------------------------------------------------
    def _plan_speed_at(self, plan: AutonomyPlan, t: float) -> tuple[float, float] | None:
        """(speed, slope) of the plan at time t, or None when t is beyond the plan's end."""
        if self._plan_id != id(plan):
            self._plan_id = id(plan)
            self._plan_speed = np.asarray(plan.speed_mps, dtype=float)
        sp = self._plan_speed
        tau = (t - plan.t0_s) / plan.dt_s
        n = sp.shape[0]
        if tau > n - 1 + 1e-9:
            return None
        if n == 1:
            return float(sp[0]), 0.0
        tau = max(tau, 0.0)
        k = min(int(tau), n - 2)
        f = tau - k
        slope = (sp[k + 1] - sp[k]) / plan.dt_s
        return float(sp[k] + f * (sp[k + 1] - sp[k])), float(slope)

    def _speed_reference(self, t: float, inp: Inputs, wheel_ok: bool) -> tuple[float, float]:
        """Reference speed and its feed-forward acceleration; safe-stop ramp as the fallback."""
        plan = inp.fresh("autonomy/plan", t)
        ref = None
        if isinstance(plan, AutonomyPlan) and wheel_ok and plan.status != "failed":
            ref = self._plan_speed_at(plan, t)
        if ref is not None:
            self._mode = "plan"
            return max(ref[0], 0.0), ref[1]
        sc = self.params.speed_control
        if self._mode != "stop":
            # Safe stop starts from the current speed, holding the current steering.
            self._mode = "stop"
            self._stop_ref = max(float(self._y[vm.U]), 0.0)
        self._stop_ref = max(0.0, self._stop_ref - sc.safe_stop_decel_mps2 * self.period_s)
        return self._stop_ref, (-sc.safe_stop_decel_mps2 if self._stop_ref > 0.0 else 0.0)

    def _wheel_torques(self, u_ref: float, a_ff: float, dt: float) -> None:
        """PI speed control -> demanded a_x within the a_x,min/max(u) bounds -> wheel torques."""
        p = self.params
        sc, dl, b = p.speed_control, p.driveline, p.body
        u = float(self._y[vm.U])
        r0 = p.tyre.radius_m
        if u_ref <= 0.0 and u < sc.standstill_speed_mps:
            # Standstill: hold the brakes, no drive.
            self._integ = 0.0
            self._a_dem = 0.0
            self._t_drive[:] = 0.0
            self._t_brake[:] = sc.hold_brake_torque_nm
            return
        uc = min(max(u, 0.0), sc.ax_poly_speed_max_mps)
        a_hi = _polyval(sc.ax_max_poly, uc)
        a_lo = _polyval(sc.ax_min_poly, uc)
        err = u_ref - u
        a_dem = a_ff + sc.kp_per_s * err + self._integ
        # Anti-windup: integrate only while the demand is inside the a_x bounds.
        if a_lo < a_dem < a_hi:
            self._integ += sc.ki_per_s2 * err * dt
            lim = sc.integrator_max_mps2
            self._integ = min(max(self._integ, -lim), lim)
        a_dem = min(max(a_dem, a_lo), a_hi)
        # Jerk bound of the spec on the demand (also keeps torque steps from exciting pitch).
        step = sc.jerk_max_mps3 * dt
        a_dem = min(max(a_dem, self._a_dem - step), self._a_dem + step)
        self._a_dem = a_dem
        # Force at the ground: vehicle inertia, the four wheels' spin inertia (4 I_w / R^2 as
        # equivalent mass) and the rolling resistance the tyres will see.
        m_eq = b.mass_kg + 4.0 * dl.wheel_spin_inertia_kgm2 / (r0 * r0)
        f_rr = p.tyre.rolling_resistance * b.mass_kg * b.gravity_mps2
        force = m_eq * a_dem + f_rr * math.tanh(max(u, 0.0) / vm.RR_SMOOTH_MPS)
        if force >= 0.0:
            force = min(force, dl.engine_power_max_w / max(u, dl.power_limit_speed_floor_mps))
            t_tot = force * r0
            tf = min(0.5 * dl.drive_front_share * t_tot, dl.drive_torque_max_nm)
            tr = min(0.5 * (1.0 - dl.drive_front_share) * t_tot, dl.drive_torque_max_nm)
            self._t_drive[:] = (tf, tf, tr, tr)
            self._t_brake[:] = 0.0
        else:
            t_tot = -force * r0
            bf = min(0.5 * dl.brake_front_share * t_tot, dl.brake_torque_max_nm)
            br = min(0.5 * (1.0 - dl.brake_front_share) * t_tot, dl.brake_torque_max_nm)
            self._t_drive[:] = 0.0
            self._t_brake[:] = (bf, bf, br, br)

    # ----------------------------------------------------------------------------------------
    def _hits_obstacle(self, x: float, y: float, yaw: float) -> list[int]:
        """Indices of obstacles whose circle intersects the vehicle's footprint rectangle."""
        if self._obs_xy.shape[0] == 0:
            return []
        rad = self.track.obstacle_radius_m
        reach = self._half_len + abs(self._foot_dx) + rad + 1.0
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = x + self._foot_dx * c, y + self._foot_dx * s
        hits = []
        for k in range(self._obs_xy.shape[0]):
            if k in self._hit or abs(self._obs_s[k] - self._s) > reach + 50.0:
                continue
            dx, dy = self._obs_xy[k, 0] - cx, self._obs_xy[k, 1] - cy
            if dx * dx + dy * dy > reach * reach:
                continue
            # Obstacle centre in the footprint frame, then the nearest rectangle point.
            lx, ly = dx * c + dy * s, -dx * s + dy * c
            nx = min(max(lx, -self._half_len), self._half_len)
            ny = min(max(ly, -self._half_wid), self._half_wid)
            if (lx - nx) ** 2 + (ly - ny) ** 2 <= rad * rad:
                hits.append(k)
        return hits

    def _event(
        self, kind: str, x: float, y: float, idx: int | None = None, detail: str = ""
    ) -> Output:
        return (
            "vehicle/event",
            VehicleEvent(
                header=schemas.unstamped(valid=True),
                kind=kind,  # type: ignore[arg-type]
                s_m=float(self._s),
                x_m=float(x),
                y_m=float(y),
                obstacle_index=idx,
                detail=detail,
            ),
        )

    # ----------------------------------------------------------------------------------------
    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        p = self.params
        outs: list[Output] = []
        # Steering: hand-wheel angle / ratio, clamped; hold the last command if the wheel is stale.
        ws = inp.fresh("wheel/state", t_s)
        wheel_ok = isinstance(ws, WheelState)
        if isinstance(ws, WheelState):
            lim = p.steering.road_wheel_max_rad
            self._delta_cmd = min(max(ws.angle_rad / p.steering.ratio, -lim), lim)

        # Substeps to cover the time since the last call (none on the first call).
        if self._t_sim is None:
            self._t_sim = t_s
            n = 0
        else:
            n = round((t_s - self._t_sim) / self._dt)
            n = max(0, min(n, p.integration.max_substeps_per_call))
            self._t_sim += n * self._dt
        dt_call = n * self._dt

        u_ref, a_ff = self._speed_reference(t_s, inp, wheel_ok)
        if not self._diverged and n > 0:
            self._wheel_torques(u_ref, a_ff, dt_call)
            self._y_prev[:] = self._y
            self._out_prev[:] = self._out
            ok = vm.advance(
                self._y, self._delta_cmd, self._t_drive, self._t_brake, self._prm, n, self._dt,
                self._out,
            )  # fmt: skip
            if not ok:  # the state or the outputs non-finite
                # Diverged: freeze at the last finite state and report it as invalid.
                self._diverged = True
                self._y[:] = self._y_prev
                self._out[:] = self._out_prev
            else:
                self._distance += math.hypot(self._y[vm.U], self._y[vm.V]) * dt_call

        # the state and outputs as Python floats at once (one call each instead of a numpy
        # scalar per field; the same values)
        y, out = self._y.tolist(), self._out.tolist()
        x, yy, yaw = y[vm.X], y[vm.Y], y[vm.PSI]
        s, lat, psi_t = self.track.project(x, yy, s_hint=self._s)
        self._s = s
        fz = out[vm.O_FZ0 : vm.O_FZ0 + 4]
        fz_min = out[vm.O_FZMIN0 : vm.O_FZMIN0 + 4]
        thr = p.tyre.liftoff_load_n
        lifted = [f <= thr for f in fz_min] if n > 0 else [False] * 4
        liftoff = any(lifted)
        if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):
            self._two_wheel_s += dt_call
        else:
            self._two_wheel_s = 0.0
        roll = y[vm.PHI]
        rolled = (
            abs(roll) > p.events.rollover_roll_rad
            or self._two_wheel_s >= p.events.rollover_two_wheel_lift_s
        )
        on_road = abs(lat) <= self.track.half_width_m
        finished = s >= self.track.length_m - 1e-6

        if not self._started:
            self._started = True
            outs.append(self._event("started", x, yy, detail=f"track {self.track.name}"))
        for k in self._hits_obstacle(x, yy, yaw):
            self._hit.add(k)
            outs.append(self._event("obstacle_hit", x, yy, idx=k))
        if on_road != self._on_road:
            outs.append(self._event("back_on_road" if on_road else "off_road", x, yy))
            self._on_road = on_road
        if liftoff and not self._liftoff:
            names = ("fl", "fr", "rl", "rr")
            which = ",".join(w for w, f in zip(names, lifted, strict=True) if f)
            outs.append(self._event("liftoff", x, yy, detail=which))
        self._liftoff = liftoff
        if rolled and not self._rollover:
            self._rollover = True
            outs.append(self._event("rollover", x, yy, detail=f"roll {roll:.3f} rad"))
        if finished and not self._finished:
            self._finished = True
            outs.append(self._event("finished", x, yy))

        lim10 = 10.0
        state = VehicleState(
            header=schemas.unstamped(valid=not self._diverged),
            x_m=x,
            y_m=yy,
            z_m=p.body.cog_height_m + y[vm.ZS],
            yaw_rad=yaw,
            pitch_rad=min(max(y[vm.THETA], -lim10), lim10),
            roll_rad=min(max(roll, -lim10), lim10),
            u_mps=y[vm.U],
            v_mps=y[vm.V],
            r_radps=y[vm.R],
            ax_mps2=out[vm.O_AX],
            ay_mps2=out[vm.O_AY],
            road_wheel_angle_rad=y[vm.DELTA],
            s_m=float(s),
            lateral_error_m=float(lat),
            heading_error_rad=float(_wrap(yaw - psi_t)),
            wheel_loads_n=fz,
            liftoff=liftoff,
            rollover=self._rollover,
            on_road=on_road,
            finished=self._finished,
            distance_m=float(self._distance),
        )
        outs.insert(0, ("vehicle/state", state))
        return outs
