"""`make mutants`: how much of each core the process-replay tests would notice breaking.

    python tests/replay/mutate.py                    # every core module, 20 mutants each
    python tests/replay/mutate.py --module services.arbiter.core --per-module 40
    python tests/replay/mutate.py --list             # print the mutants, run nothing

For every module a core of the replay cases comes from, a deterministic list of one-line
mutations is generated from its AST (a comparison negated, + and -, * and / swapped, a constant
scaled by 1.1 or 0 -> 1, a condition negated, a min/max clamp dropped, and/or swapped, a `not` or
a unary minus dropped, True/False swapped) and spread evenly over the module. Each mutant runs
that module's replay tests in a fresh pytest process, with the mutated source loaded in place of
the module by an import hook (tests/replay/mutant_hook.py): the working tree is never written.
A mutant is killed when the tests fail (or time out), survives when they pass. Mutants that
no replay can tell from the original are declared in EQUIVALENT, each with the reason, and are
neither run nor counted (`--equivalents` runs them to confirm that they survive).

Functions that the replay does not run by design (post-trial queries of a core) are not mutated;
they are listed in NOT_REPLAYED with the reason.
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "helpers"))

#: Methods outside the replayed behaviour (not step/shutdown/done or what they call): queries
#: for tests and the in-silico session engine after a trial.
NOT_REPLAYED: dict[str, tuple[str, ...]] = {
    "services.vehicle.core": ("state_vector", "speed_mode", "diverged"),
    "services.participant.core": ("experience", "remember", "survey"),
    "services.surveillance.core": ("outcomes", "ignored", "summary", "planned"),
}

#: Mutants that no replay can tell from the original, reviewed one by one: (line before, line
#: after, why). They are not run and not counted; `--equivalents` runs them to confirm that
#: they survive. Most are guards for inputs a recorded trial does not contain (non-finite or
#: out-of-range hardware readings, clock steps backwards), float tolerances, and branches of
#: configurations other than config/*.yaml's.
_TOL = "a float tolerance: 10 % of it changes no comparison of the replay's values"
_CLOCK = "the trial clock never runs backwards (the clamp guards a clock that steps back)"
_SIM_WHEEL = (
    "a guard of a hardware reading: the replayed gateway reads the simulated wheel, whose "
    "readings are always ok, finite and within range"
)
_FINITE_IN = (
    "only finite values reach it: the bus's schema admits finite torques only (Torque) and the "
    "simulated wheel's readings are always ok"
)
#: A fourth element names the function the line is in, where the same line occurs in several.
EQUIVALENT: dict[str, tuple[tuple[str, ...], ...]] = {
    "services.arbiter.core": (
        (
            "i = min(int(k), n - 2) if n > 1 else 0",
            "i = min(int(k), n - (3)) if n > 1 else 0",
            "differs only for k > n - 2, a plan older than 3.9 s: stale after 3 s (its deadline "
            "in schemas/topics.py) and never sampled that late",
        ),
        (
            "self.engage_prev = False",
            "self.engage_prev = (True)",
            "the value at creation: it is read only with was_engaged, which needs a step that "
            "saw the wheel engaged, and every step sets it at its end",
        ),
        (
            "i = min(int(k), n - 2) if n > 1 else 0",
            "i = (int(k)) if n > 1 else 0",
            "differs only at k = n - 1 exactly (f then 0 instead of 1): the same last sample",
        ),
        (
            "self.button_prev = False",
            "self.button_prev = (True)",
            "the value at creation: the recorded wheel's resume button is not pressed at the "
            "first step, which sets it",
        ),
        (
            "beta = min(max(beta, 0.0), self.p.beta_max)",
            "beta = min((beta), self.p.beta_max)",
            "Eq. 3.2's beta is at least s1 >= 0.1, Eq. 3.4 adds dbeta >= 0 (e <= 1), the other "
            "modes give 1: never below 0",
        ),
        (
            "inside = -1e-9 <= k <= n - 1 + 1e-9",
            "inside = -1e-9 <= k <= n - 1 + (1.1000000000000001e-09)",
            _TOL,
        ),
        (
            "i = min(int(k), n - 2) if n > 1 else 0",
            "i = min(int(k), (n + 2)) if n > 1 else 0",
            "differs only at k = n - 1 exactly, where both interpolate to the last sample",
        ),
        (
            "f = k - i if n > 1 else 0.0",
            "f = k - i if n > (2) else 0.0",
            "every plan has 80 samples (horizon_s / plan_dt_s): n > 1 and n > 2 agree",
        ),
        (
            "k = min(max(k, 0.0), n - 1.0)",
            "k = min(max(k, 0.0), n - (1.1))",
            "k > n - 1.1 is a plan older than 3.945 s (80 samples of 0.05 s): a plan is stale "
            "after 3 s (its deadline in schemas/topics.py) and never sampled that late",
        ),
        (
            "k = min(max(k, 0.0), n - 1.0)",
            "k = min(max(k, 0.0), (n + 1.0))",
            "k > n - 1 is a plan older than 3.95 s (80 samples of 0.05 s): a plan is stale "
            "after 3 s (its deadline in schemas/topics.py) and never sampled that late",
        ),
        (
            "dt = self.period_s if self.t_prev is None else max(0.0, t_s - self.t_prev)",
            "dt = self.period_s if self.t_prev is None else (t_s - self.t_prev)",
            _CLOCK,
        ),
        (
            'tau_ff, tau_a, flags = 0.0, 0.0, [*flags, "non-finite"]',
            'tau_ff, tau_a, flags = 0.0, (1.0), [*flags, "non-finite"]',
            "the NaN guard: tau_ff is finite for finite inputs (the schemas admit no NaN)",
        ),
    ),
    "services.arbiter.consolidation": (
        (
            "if z >= 0:",
            "if z >= (1):",
            "both branches are the same logistic E / (E + 1); the test only picks the form that "
            "cannot overflow",
        ),
    ),
    "services.autonomy.core": (
        (
            "if not (t_s - 0.2 <= t_meas <= t_s):",
            "if not (t_s - (0.22000000000000003) <= t_meas <= t_s):",
            "a fresh recorded vehicle state is 0-30 ms old: the 0.2 s and 0.22 s bounds agree",
        ),
        (
            "if self.latency_s >= 0:",
            "if self.latency_s >= (1):",
            "config/autonomy.yaml: nmpc_latency_compensation_s -1 (the executor's estimate), "
            "below 0 and below 1 alike",
        ),
        (
            "solver=res.solver[:32],",
            "solver=res.solver[:(33)],",
            "the solver names (geometric, ipopt) are far shorter than 32 characters",
        ),
        (
            'if rp.latency_mode == "emulated" and rp.latency_source == "samples":',
            "if (rp.latency_mode == 'emulated' or rp.latency_source == 'samples'):",
            "emulated in every replay: `and` and `or` agree (and with the fixed latency of "
            "config/nmpc.yaml it returns on the line before)",
        ),
        (
            "return max(0.0, min(recent)) if recent else 0.0",
            "return (min(recent)) if recent else 0.0",
            "threaded (real-time) latency only; a replay emulates it, and latencies are >= 0",
        ),
        (
            "return max(0.0, min(recent)) if recent else 0.0",
            "return max(0.0, min(recent)) if recent else (1.0)",
            "threaded (real-time) latency only; a replay emulates it",
        ),
        (
            "return max(0.0, min(recent)) if recent else 0.0",
            "return max(0.0, min(recent)) if (not recent) else 0.0",
            "threaded (real-time) latency only; a replay emulates it",
        ),
        (
            "return max(0.0, min(recent)) if recent else 0.0",
            "return max((1.0), min(recent)) if recent else 0.0",
            "threaded (real-time) latency only; a replay emulates it",
        ),
        (
            "recent = self.receding.latencies_s[-20:]",
            "recent = self.receding.latencies_s[(20):]",
            "threaded (real-time) latency only; a replay emulates it",
        ),
        (
            "recent = self.receding.latencies_s[-20:]",
            "recent = self.receding.latencies_s[-(21):]",
            "threaded (real-time) latency only; a replay emulates it",
        ),
        (
            "n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))",
            "n = max(0, math.ceil(((t_eff_s - t) / self.plant.dt_s + 1e-09)))",
            _TOL,
        ),
        (
            "solve_time_ms=float(max(0.0, res.solve_time_ms)),",
            "solve_time_ms=float((res.solve_time_ms)),",
            "solve_time_ms is a measured wall time: ignored by the replay's comparison",
        ),
        (
            "solve_time_ms=float(max(0.0, res.solve_time_ms)),",
            "solve_time_ms=float(max((1.0), res.solve_time_ms)),",
            "solve_time_ms is a measured wall time: ignored by the replay's comparison",
        ),
        (
            "rate = 0.0",
            "rate = (1.0)",
            "no wheel state at an NMPC tick: never in the recording (its wheel gateway was "
            "never stopped)",
        ),
        (
            "n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))",
            "n = (math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-09))",
            "t_eff_s - t includes the solve latency (0.22 s, or at least 0.15 s drawn): never "
            "a negative number of prediction steps",
        ),
        (
            "n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))",
            "n = max((1), math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))",
            "t_eff_s - t includes the 0.22 s solve latency: at least 22 prediction steps",
        ),
        (
            "n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))",
            "n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - (1.1000000000000001e-09)))",
            _TOL,
        ),
    ),
    "services.driver.core": (
        (
            "if so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m:",
            "if so not in self.seen and (0.0 <= so - veh.s_m > p.obstacle_preview_m):",
            "every obstacle then counts as seen while still far ahead; a lane change acts only "
            "from avoid_ramp_in_m (50 m) before the preview point (at most 25 m ahead), inside "
            "the 80 m at which the original notices it (config/driver.yaml)",
        ),
        (
            "if so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m:",
            "if so not in self.seen and (1.0) <= so - veh.s_m <= p.obstacle_preview_m:",
            "an obstacle is noticed 80 m ahead (obstacle_preview_m), long before it is within 1 m",
        ),
        (
            "if so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m:",
            "if (not (so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m)):",
            "every obstacle then counts as seen from the first step; a lane change acts only "
            "from avoid_ramp_in_m (50 m) before the preview point (at most 25 m ahead), inside "
            "the 80 m at which the original notices it (config/driver.yaml)",
        ),
        (
            "u = max(veh.u_mps, 0.0)",
            "u = (veh.u_mps)",
            "u enters only as max(lookahead_min_m, lookahead_time_s * u): a negative u gives the "
            "same minimum",
        ),
        (
            "if so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m:",
            "if (so not in self.seen or 0.0 <= so - veh.s_m <= p.obstacle_preview_m):",
            "config/driver.yaml: ramp-in (50 m) plus the look-ahead stays inside the preview "
            "(80 m), so an obstacle is seen before its lane change starts either way",
        ),
        (
            "u = max(veh.u_mps, 0.0)",
            "u = max(veh.u_mps, (1.0))",
            "below 1 m/s the look-ahead is its minimum (7 m > 1 s x 1 m/s) either way",
        ),
    ),
    "services.participant.core": (
        (
            "return max(0.0, tlc - max(0.0, t_s - f.t_s))",
            "return (tlc - max(0.0, t_s - f.t_s))",
            "its one caller compares it with a positive margin: a negative time and 0 decide alike",
        ),
        (
            "if len(self._screens) > 64:",
            "if len(self._screens) > (65):",
            "a bound on the screens it remembers: no replayed trial shows 64",
        ),
        (
            "self._paddle: tuple[bool, bool] = (False, False)",
            "self._paddle: tuple[bool, bool] = (False, (True))",
            "the value at creation: the first step resets it (t >= _paddle_until = -1) before "
            "it is published",
        ),
        (
            "self._paddle: tuple[bool, bool] = (False, False)",
            "self._paddle: tuple[bool, bool] = ((True), False)",
            "the value at creation: the first step resets it (t >= _paddle_until = -1) before "
            "it is published",
        ),
        (
            "return 0.0",
            "return (1.0)",
            "its one caller (_defer) returns before it when |lateral| > the tolerance; equal "
            "floats exactly never occur",
            "time_to_tolerance_s",
        ),
        (
            "if percept is not None and self.view.percept_new:",
            "if (percept is not None or self.view.percept_new):",
            "a new percept is never None (Perception.look sets percept_new only when it hands "
            "one on)",
        ),
        (
            "self._paddle_until = -1.0",
            "self._paddle_until = (1.0)",
            "before the first press the paddles are released either way",
        ),
        (
            "self.tau_h = 0.0",
            "self.tau_h = (1.0)",
            "a post-trial attribute, written at every step before anything reads it",
        ),
        ("if abs(v) < 1e-6:", "if abs(v) < (1.1e-06):", _TOL),
        (
            "if k in self._passed or f.s_m < so:",
            "if k in self._passed or (f.s_m >= so):",
            "counts the hits it noticed for the post-trial surveys only (no output)",
        ),
        (
            "self._screens[m.set_id] = m.threat_area_px > 0.0 and m.threat_contrast > 0.0",
            "self._screens[m.set_id] = (m.threat_area_px > 0.0 or m.threat_contrast > 0.0)",
            "the surveillance core draws a threat with both area and contrast, or neither",
        ),
        (
            "if t_s + 1e-9 >= self._next_eye_t:",
            "if t_s + (1.1000000000000001e-09) >= self._next_eye_t:",
            _TOL,
        ),
        (
            "self._next_eye_t = t_s + 1.0 / EYE_RATE_HZ",
            "self._next_eye_t = t_s + (1.0 * EYE_RATE_HZ)",
            "the resynchronisation after a missed eye sample: a core stepped every 10 ms never "
            "misses one",
        ),
    ),
    "services.surveillance.core": (
        (
            "self.task.start(0.0)",
            "self.task.start((1.0))",
            "the surveillance-only mode (schedule_by='time'): a trial's factory never builds it",
        ),
        (
            "progress = veh.s_m / (self.track_length_m or 1.0)",
            "progress = veh.s_m / (self.track_length_m or (1.1))",
            "the track length is always known when the task runs (a track has a length > 0)",
        ),
        ("deadline_s=max(0.0, t_s),", "deadline_s=(t_s),", _CLOCK),
        (
            "return min(h.t_sim_s, t_s) if h.seq > 0 else t_s",
            "return (h.t_sim_s) if h.seq > 0 else t_s",
            "an answer is stamped before it is received: never later than the step that sees it",
        ),
    ),
    "services.vehicle.core": (
        (
            "k = min(int(tau), n - 2)",
            "k = min(int(tau), n - (3))",
            "differs only for tau > n - 2, a plan older than 3.9 s: stale after 3 s (its "
            "deadline in schemas/topics.py) and never sampled that late",
        ),
        (
            "return self._stop_ref, (-sc.safe_stop_decel_mps2 if self._stop_ref > 0.0 else 0.0)",
            "return self._stop_ref, (-sc.safe_stop_decel_mps2 if self._stop_ref > 0.0 else (1.0))",
            "a zero speed reference at a standstill: the standstill hold brakes the wheels "
            "whatever the feed-forward acceleration",
        ),
        (
            "self._diverged = True",
            "self._diverged = (False)",
            "the plant never diverges (a non-finite state) in a replay",
        ),
        (
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):",
            "if ((lifted[0] and lifted[2]) and (lifted[1] and lifted[3])):",
            "no two tyres lift together in any replay (the swerve lifts one rear tyre at a time; "
            "harder steering saturates at the road-wheel limit)",
        ),
        (
            "return max(ref[0], 0.0), ref[1]",
            "return (ref[0]), ref[1]",
            "the planners never plan a negative speed",
        ),
        (
            "force = min(force, dl.engine_power_max_w / max(u, dl.power_limit_speed_floor_mps))",
            "force = (force)",
            "the demanded acceleration is bounded by ax_max(u) (config/vehicle.yaml), whose "
            "force stays under the engine's power at every speed (3.2 kN against 7.1 kN at "
            "20 m/s, 9.1 kN against 142 kN at 1 m/s)",
        ),
        (
            "n = max(0, min(n, p.integration.max_substeps_per_call))",
            "n = (min(n, p.integration.max_substeps_per_call))",
            _CLOCK,
        ),
        (
            "n = max(0, min(n, p.integration.max_substeps_per_call))",
            "n = max((1), min(n, p.integration.max_substeps_per_call))",
            "every replayed step after the first covers 10 ms (10 substeps): n is never 0 there",
        ),
        (
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):",
            "if (lifted[0] and lifted[(3)]) or (lifted[1] and lifted[3]):",
            "no two tyres lift together in any replay (the swerve lifts one rear tyre at a time; "
            "harder steering saturates at the road-wheel limit)",
        ),
        (
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):",
            "if (lifted[(1)] and lifted[2]) or (lifted[1] and lifted[3]):",
            "no two tyres lift together in any replay (the swerve lifts one rear tyre at a time; "
            "harder steering saturates at the road-wheel limit)",
        ),
        (
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):",
            "if (lifted[0] and lifted[2]) or (lifted[(2)] and lifted[3]):",
            "no two tyres lift together in any replay (the swerve lifts one rear tyre at a time; "
            "harder steering saturates at the road-wheel limit)",
        ),
        (
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[3]):",
            "if (lifted[0] and lifted[2]) or (lifted[1] and lifted[(4)]):",
            "no two tyres lift together in any replay (the swerve lifts one rear tyre at a time; "
            "harder steering saturates at the road-wheel limit)",
        ),
        (
            "if self._obs_xy.shape[0] == 0:",
            "if self._obs_xy.shape[(1)] == 0:",
            "every replayed track has obstacles: the array is (n, 2) with n >= 1, so shape[0] "
            "== 0 and shape[1] == 0 are both false",
        ),
        (
            "n = max(0, min(n, p.integration.max_substeps_per_call))",
            "n = max(0, (n))",
            "a replay steps the vehicle every 10 ms: 10 substeps, far under the cap",
        ),
        (
            "pitch_rad=min(max(y[vm.THETA], -lim10), lim10),",
            "pitch_rad=(max(y[vm.THETA], -lim10)),",
            "a pitch beyond 10 rad needs a diverged plant, which is frozen before it publishes",
        ),
    ),
    "services.wheel_gateway.core": (
        ("return 0.0, False", "return (1.0), False", _SIM_WHEEL),
        ("_ANGLE_MAX_RAD = 4.0", "_ANGLE_MAX_RAD = (4.4)", _SIM_WHEEL + " (end stops at 90 deg)"),
        ("_RATE_MAX_RADPS = 100.0", "_RATE_MAX_RADPS = (110.00000000000001)", _SIM_WHEEL),
        ("return 0.0, False", "return 0.0, (True)", _SIM_WHEEL),
        (
            "pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else 0.0",
            "pedal = float((max(r.pedal, 0.0))) if math.isfinite(r.pedal) else 0.0",
            _SIM_WHEEL,
        ),
        (
            "engage = False",
            "engage = (True)",
            "the supervisor lost: the envelope was just stopped (disengaged, no edge armed), so "
            "engage True cannot engage it, and what it changes (the reason) is not published",
            "step",
        ),
        (
            "engage = False",
            "engage = (True)",
            "the emergency stop: the envelope is stopped just before and after its step, so "
            "engage True cannot engage it, and what it changes (the reason) is not published",
            "step#2",
        ),
        (
            "return float(min(max(x, -lim), lim)), abs(x) <= lim",
            "return float(min((x), lim)), abs(x) <= lim",
            _SIM_WHEEL,
        ),
        (
            "self.estop = False",
            "self.estop = (True)",
            "the value at creation: every step sets it from the input before anything reads it",
        ),
        (
            "backend=self.backend.name[:32],",
            "backend=self.backend.name[:(33)],",
            "the backends' names are far shorter than 32 characters",
        ),
        (
            "self.closed = True",
            "self.closed = (False)",
            "shutdown is called once per process (the flag guards a second call)",
        ),
        (
            "tripped = self.status.watchdog_tripped if self.status is not None else True",
            "tripped = self.status.watchdog_tripped if self.status is not None else (False)",
            "a shutdown before the first step (no status yet): every replay steps first",
        ),
        (
            "return float(min(max(x, -lim), lim)), abs(x) <= lim",
            "return float((max(x, -lim))), abs(x) <= lim",
            _SIM_WHEEL,
        ),
        (
            "_TORQUE_MAX_NM = 50.0",
            "_TORQUE_MAX_NM = (55.00000000000001)",
            _SIM_WHEEL + " (a 50 Nm hand torque is no person's)",
        ),
        (
            "engage = bool(cmd.engage and cmd.header.valid)",
            "engage = bool((cmd.engage or cmd.header.valid))",
            "the arbiter stamps valid = engage on every command: the two never differ",
        ),
        (
            "tau_cmd, engage, age = None, False, None",
            "tau_cmd, engage, age = None, (True), None",
            "no command yet: the envelope's watchdog holds it disengaged whatever engage says",
        ),
        (
            "tau_h = reading.tau_h_nm if (reading.ok and reading.tau_h_ok) else None",
            "tau_h = reading.tau_h_nm if ((reading.ok or reading.tau_h_ok)) else None",
            _SIM_WHEEL,
        ),
        (
            "pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else 0.0",
            "pedal = float(min((r.pedal), 1.0)) if math.isfinite(r.pedal) else 0.0",
            _SIM_WHEEL,
        ),
        (
            "pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else 0.0",
            "pedal = float(min(max(r.pedal, 0.0), (1.1))) if math.isfinite(r.pedal) else 0.0",
            _SIM_WHEEL,
        ),
        (
            "pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else 0.0",
            "pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else (1.0)",
            _SIM_WHEEL,
        ),
        (
            "valid = r.ok and r.tau_h_ok and ok_a and ok_r and ok_t",
            "valid = (r.ok or r.tau_h_ok or ok_a or ok_r or ok_t)",
            _SIM_WHEEL,
        ),
        (
            "self.backend.apply(0.0, t_s)",
            "self.backend.apply((1.0), t_s)",
            "shutdown: the wheel is read again at the same instant, before the torque can act",
        ),
    ),
    "services.wheel_gateway.envelope": (
        ("dt = 0.0", "dt = (1.0)", "the first step: disengaged, the output is 0 whatever dt"),
        (
            "return x is not None and isinstance(x, (int, float)) and math.isfinite(x)",
            "return (x is not None or isinstance(x, (int, float)) or math.isfinite(x))",
            _FINITE_IN + "; None is ruled out before each call",
        ),
        (
            "self.out = 0.0",
            "self.out = (1.0)",
            "the step after a stop runs disengaged (the stop forces engage False), which "
            "sets the output to 0 before any step can engage",
            "stop",
        ),
        (
            "self._disengage(fault=True)",
            "self._disengage(fault=(False))",
            "the non-finite command and unknown driver torque branches: " + _FINITE_IN,
            "step#2",
        ),
        (
            "self._disengage(fault=True)",
            "self._disengage(fault=(False))",
            "the non-finite command and unknown driver torque branches: " + _FINITE_IN,
            "step#3",
        ),
        (
            "self._disengage(fault=False)",
            "self._disengage(fault=(True))",
            "a release: the next line arms the rising edge whatever the fault flag did",
        ),
        (
            "self.armed = False",
            "self.armed = (True)",
            "on engaging: the flag is read only while not engaged, and every way out of engaged "
            "(a fault, a release, the stop) sets it first",
            "step",
        ),
        ("dt = max(0.0, t_s - self.t_prev)", "dt = (t_s - self.t_prev)", _CLOCK),
        (
            "cmd, tau_h = float(tau_cmd_nm or 0.0), float(tau_h_nm or 0.0)",
            "cmd, tau_h = float(tau_cmd_nm or 0.0), float(tau_h_nm or (1.0))",
            "a driver torque of exactly 0 read as 1 Nm: still under the 3.5 Nm allowance, the "
            "only use of it (config/wheel_gateway.yaml)",
        ),
    ),
    "services.workload.core": (
        (
            "self.params = params or load_workload_params()",
            "self.params = (params and load_workload_params())",
            "the factory (services.workload.build) passes load_workload_params(): the same "
            "parameters either way",
        ),
    ),
    "services.workload.estimator": (
        (
            "span = float(win.t[-1] - self._first_t) + self.period if self._first_t is not None "
            "else 0.0",
            "span = float(win.t[-1] - self._first_t) + self.period if self._first_t is not None "
            "else (1.0)",
            "no sample yet: update() returns before this when the buffer is empty",
        ),
        ("and span >= self.fp.window_s - 1e-6", "and span >= self.fp.window_s - (1.1e-06)", _TOL),
        (
            "raw_w = self.op.w_moderate + (self.op.w_high - self.op.w_moderate) * self._post",
            "raw_w = self.op.w_moderate + ((self.op.w_high + self.op.w_moderate)) * self._post",
            "the probability mapping: config/workload.yaml maps w by decision",
        ),
        (
            "raw_w = self.op.w_moderate + (self.op.w_high - self.op.w_moderate) * self._post",
            "raw_w = self.op.w_moderate + ((self.op.w_high - self.op.w_moderate) / self._post)",
            "the probability mapping: config/workload.yaml maps w by decision",
        ),
        (
            "raw_w = self.op.w_moderate + (self.op.w_high - self.op.w_moderate) * self._post",
            "raw_w = (self.op.w_moderate - (self.op.w_high - self.op.w_moderate) * self._post)",
            "the probability mapping: config/workload.yaml maps w by decision",
        ),
        (
            "self.baseline = PupilBaseline(lm, rm, max(len(self._base_l), len(self._base_r)))",
            "self.baseline = PupilBaseline(lm, rm, (len(self._base_l)))",
            "n_samples is informational: the features read the diameters only",
        ),
        (
            "def update(self, stale: bool = False, keep_features: bool = False) -> EstimateData:",
            "def update(self, stale: bool = False, keep_features: bool = (True)) -> EstimateData:",
            "the features kept for inspection are not published",
        ),
        (
            "w=min(100.0, max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w=min((110.00000000000001), max(0.0, w)), e=min(1.0, max(0.0, e)), "
            "p_high=float(self._post),",
            "w is a moving average of values between w_moderate and w_high (50 and 100)",
        ),
        (
            "p_window=p_window, model_probs=probs, confidence=float(min(1.0, max(0.0, conf))),",
            "p_window=p_window, model_probs=probs, confidence=float((max(0.0, conf))),",
            "conf = |2 P(high) - 1| x a valid fraction: never above 1",
        ),
        (
            "w=min(100.0, max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w=min(100.0, max((1.0), w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w is a moving average of values between w_moderate and w_high (50 and 100)",
        ),
        (
            "p_window=p_window, model_probs=probs, confidence=float(min(1.0, max(0.0, conf))),",
            "p_window=p_window, model_probs=probs, confidence=float(min((1.1), max(0.0, conf))),",
            "conf = |2 P(high) - 1| x a valid fraction: never above 1",
        ),
        (
            "w=min(100.0, max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w=(max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w is a moving average of values between w_moderate and w_high (within 0..100)",
        ),
        (
            "w=min(100.0, max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),",
            "w=min(100.0, max(0.0, w)), e=min((1.1), max(0.0, e)), p_high=float(self._post),",
            "e is a moving average of fractions of samples (within 0..1)",
        ),
        (
            "p_window=p_window, model_probs=probs, confidence=float(min(1.0, max(0.0, conf))),",
            "p_window=p_window, model_probs=probs, confidence=float(min(1.0, (conf))),",
            "conf = |2 P(high) - 1| x a valid fraction: never below 0",
        ),
        (
            "self._base_l or self._base_r",
            "(self._base_l and self._base_r)",
            "the recorded tracker reports both pupils or neither (no one-eyed sample in the log)",
        ),
    ),
    "services.workload.known": (
        (
            "p_high = min(1.0, max(0.0, (self.w - 50.0) / 50.0))",
            "p_high = (max(0.0, (self.w - 50.0) / 50.0))",
            "w <= 100 (TrialConfig's known:W range): (w - 50) / 50 <= 1",
        ),
        (
            "p_high = min(1.0, max(0.0, (self.w - 50.0) / 50.0))",
            "p_high = min((1.1), max(0.0, (self.w - 50.0) / 50.0))",
            "w <= 100 (TrialConfig's known:W range): (w - 50) / 50 <= 1",
        ),
    ),
}

_NEGATED_CMP: dict[type[ast.cmpop], type[ast.cmpop]] = {
    ast.Lt: ast.GtE,
    ast.GtE: ast.Lt,
    ast.Gt: ast.LtE,
    ast.LtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.Is: ast.IsNot,
    ast.IsNot: ast.Is,
    ast.In: ast.NotIn,
    ast.NotIn: ast.In,
}
_SWAPPED_BIN: dict[type[ast.operator], type[ast.operator]] = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.FloorDiv: ast.Mult,
    ast.Pow: ast.Mult,
    ast.Mod: ast.FloorDiv,
}


@dataclass(frozen=True)
class Mutant:
    module: str
    index: int  # position in the module's list
    line: int
    kind: str
    before: str  # the original line, stripped
    after: str  # the mutated line, stripped
    source: str  # the whole mutated module
    #: the function the line is in, with "#n" for the n-th occurrence (from 1) of the same
    #: (before, after) pair in it after the first: "step", "step#2"
    function: str = ""

    def describe(self) -> str:
        return f"{self.module}:{self.line} {self.kind}: {self.before}  ->  {self.after}"


def _skipped_nodes(tree: ast.Module, skip_functions: tuple[str, ...]) -> set[int]:
    """ids of nodes never mutated: annotations, decorators, docstrings, params models,
    TYPE_CHECKING blocks, __all__, the functions in `skip_functions`."""
    skip: set[int] = set()

    def mark(node: ast.AST | None) -> None:
        if node is not None:
            skip.update(id(n) for n in ast.walk(node))

    for node in ast.walk(tree):
        if isinstance(node, ast.AnnAssign | ast.arg):
            mark(node.annotation)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            for d in node.decorator_list:
                mark(d)  # @dataclass(frozen=True): the flags forbid misuse, they change no value
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            mark(node.returns)
            if node.name in skip_functions:
                mark(node)
        if _is_params_model(node) or _is_type_checking(node) or _is_all(node):
            mark(node)
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            mark(node)  # docstrings
    return skip


def _is_params_model(node: ast.AST) -> bool:
    """A params model: its fields' validation bounds (the values are in config/*.yaml)."""
    return isinstance(node, ast.ClassDef) and any(
        isinstance(b, ast.Name) and b.id in ("Params", "BaseModel") for b in node.bases
    )


def _is_type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _is_all(node: ast.AST) -> bool:
    return isinstance(node, ast.Assign) and any(
        isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
    )


def _candidates(node: ast.AST) -> Iterator[tuple[str, ast.AST]]:
    """(kind, replacement node) for each mutation of `node` itself."""
    if isinstance(node, ast.Compare):
        for i, op in enumerate(node.ops):
            neg = _NEGATED_CMP.get(type(op))
            if neg is not None:
                new = copy.deepcopy(node)
                new.ops[i] = neg()
                yield "negate comparison", new
    elif isinstance(node, ast.BinOp) and type(node.op) in _SWAPPED_BIN:
        new = copy.deepcopy(node)
        new.op = _SWAPPED_BIN[type(node.op)]()
        yield "swap operator", new
    elif isinstance(node, ast.BoolOp):
        new = copy.deepcopy(node)
        new.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        yield "swap and/or", new
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not | ast.USub):
        yield ("drop not" if isinstance(node.op, ast.Not) else "drop minus"), node.operand
    elif (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id in ("min", "max")
        and len(node.args) == 2
        and not node.keywords
    ):
        consts = [isinstance(a, ast.Constant) for a in node.args]
        keep = node.args[consts.index(False)] if consts.count(True) == 1 else node.args[0]
        yield f"drop {node.func.id}", keep
    elif isinstance(node, ast.Constant) and type(node.value) in (int, float):
        v = node.value
        if v == 0:
            new_v: float = 1 if isinstance(v, int) else 1.0
        elif isinstance(v, int):
            new_v = v + 1
        else:
            new_v = v * 1.1
        yield "change constant", ast.Constant(new_v)
    elif isinstance(node, ast.Constant) and isinstance(node.value, bool):
        yield "swap True/False", ast.Constant(not node.value)


def _conditions(node: ast.AST) -> Iterator[tuple[str, ast.AST, ast.AST]]:
    """(kind, the test node, its negation) of an if/while/conditional expression."""
    if isinstance(node, ast.If | ast.While | ast.IfExp):
        t = node.test
        # a single comparison or a `not x` is negated by the comparison and `not` mutations
        if isinstance(t, ast.Compare) and len(t.ops) == 1 and type(t.ops[0]) in _NEGATED_CMP:
            return
        if isinstance(t, ast.UnaryOp) and isinstance(t.op, ast.Not):
            return
        yield "negate condition", t, ast.UnaryOp(ast.Not(), copy.deepcopy(t))


def _replace_segment(lines: list[str], node: ast.AST, new: ast.AST) -> list[str] | None:
    """The module's lines with `node` (on one line) replaced by `new`, parenthesised."""
    ln, end = getattr(node, "lineno", None), getattr(node, "end_lineno", None)
    if ln is None or ln != end:
        return None
    c0, c1 = node.col_offset, node.end_col_offset  # type: ignore[attr-defined]
    line = lines[ln - 1]
    # col offsets count UTF-8 bytes
    raw = line.encode()
    text = "(" + ast.unparse(new) + ")"
    out = list(lines)
    out[ln - 1] = (raw[:c0] + text.encode() + raw[c1:]).decode()
    return out


def candidates(module: str) -> list[Mutant]:
    """Every one-line mutant of the module, in source order."""
    return _candidates_of(module, module_path(module).read_text())


def _matches(m: Mutant, d: tuple[str, ...]) -> bool:
    return m.before == d[0] and m.after == d[1] and (len(d) < 4 or m.function == d[3])


def equivalent(m: Mutant) -> str | None:
    """Why `m` is declared equivalent in the replay (EQUIVALENT), or None."""
    for d in EQUIVALENT.get(m.module, ()):
        if _matches(m, d):
            return d[2]
    return None


def mutants(module: str, limit: int | None = None) -> list[Mutant]:
    """The mutants run: the candidates less the declared equivalents; with `limit`, that many
    spread evenly over the module."""
    pool = [m for m in candidates(module) if equivalent(m) is None]
    if limit is not None and len(pool) > limit:
        pool = [pool[int((i + 0.5) * len(pool) / limit)] for i in range(limit)]
    return pool


def stale_declarations(module: str) -> list[tuple[str, ...]]:
    """Declared equivalents that match no mutant of the module any more (the code changed)."""
    have = candidates(module)
    return [d for d in EQUIVALENT.get(module, ()) if not any(_matches(m, d) for m in have)]


@cache
def _candidates_of(module: str, src: str) -> list[Mutant]:
    tree = ast.parse(src)
    skip = _skipped_nodes(tree, NOT_REPLAYED.get(module, ()))
    lines = src.splitlines(keepends=True)
    found: list[tuple[int, int, str, str]] = []  # (line, col, kind, mutated source)
    seen: set[str] = set()
    parents = {id(c): n for n in ast.walk(tree) for c in ast.iter_child_nodes(n)}

    def statement(node: ast.AST) -> ast.stmt:
        while not isinstance(node, ast.stmt):
            node = parents[id(node)]
        return node

    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        subs: list[tuple[str, ast.AST, ast.AST]] = [(k, node, n) for k, n in _candidates(node)]
        subs += list(_conditions(node))
        for kind, target, new in subs:
            new_lines = _replace_segment(lines, target, new)
            if new_lines is None:
                continue
            text = "".join(new_lines)
            if text == src or text in seen or not _same_but(statement(target), target, new, text):
                continue
            seen.add(text)
            found.append((target.lineno, target.col_offset, kind, text))  # type: ignore[attr-defined]
    found.sort(key=lambda f: (f[0], f[1], f[2]))
    funcs = sorted(
        (n.lineno, n.end_lineno or n.lineno, n.name)
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
    )

    def function_of(ln: int) -> str:
        inner = [f for f in funcs if f[0] <= ln <= f[1]]
        return inner[-1][2] if inner else ""  # the innermost: the latest start

    out = []
    count: dict[tuple[str, str, str], int] = {}
    for i, (ln, _, kind, text) in enumerate(found):
        before = lines[ln - 1].strip()
        after = text.splitlines()[ln - 1].strip()
        fn = function_of(ln)
        n = count[(fn, before, after)] = count.get((fn, before, after), 0) + 1
        fn_n = fn + (f"#{n}" if n > 1 else "")
        out.append(Mutant(module, i, ln, kind, before, after, text, fn_n))
    return out


def _same_but(stmt: ast.stmt, target: ast.AST, new: ast.AST, text: str) -> bool:
    """The mutated text parses, and its statement at `stmt`'s place is `stmt` with exactly
    `target` replaced by `new` (the other lines are untouched text)."""
    try:
        got = ast.parse(text)
    except SyntaxError:
        return False
    for n in ast.walk(got):
        if (
            isinstance(n, type(stmt))
            and n.lineno == stmt.lineno
            and n.col_offset == stmt.col_offset
        ):
            return ast.dump(n) == ast.dump(_with(stmt, target, new))
    return False


def _with(node: object, target: ast.AST, new: ast.AST) -> object:
    """A copy of `node` with `target` (found by identity) replaced by `new`."""
    if node is target:
        return new
    if isinstance(node, list):
        return [_with(v, target, new) for v in node]
    if isinstance(node, ast.AST):
        return type(node)(**{k: _with(v, target, new) for k, v in ast.iter_fields(node)})
    return node


def module_path(module: str) -> Path:
    return REPO / (module.replace(".", "/") + ".py")


def case_modules() -> dict[str, list[str]]:
    """module -> the replay cases whose core comes from it."""
    import replay_cases as rc

    out: dict[str, list[str]] = {}
    for c in rc.CASES:
        for m in (c.module, *c.delegates):
            out.setdefault(m, []).append(c.name)
    return out


@dataclass
class Outcome:
    mutant: Mutant
    status: str  # killed | survived | timeout | not-loaded
    wall_s: float


def _pytest(cases: list[str], env: dict[str, str], timeout_s: float) -> tuple[int | None, str]:
    expr = " or ".join(f"test_replay[{c}]" for c in cases)
    cmd = [
        sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-p", "mutant_hook",
        "-p", "no:durations_report", "--no-cov", "-o", "addopts=",
        str(REPO / "tests" / "replay" / "test_replay.py"), "-k", expr,
    ]  # fmt: skip
    try:
        p = subprocess.run(
            cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout_s
        )
    except subprocess.TimeoutExpired:
        return None, ""
    return p.returncode, p.stdout + p.stderr


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = dict(os.environ)
    hook_dir = str(REPO / "tests" / "replay")
    env["PYTHONPATH"] = os.pathsep.join([hook_dir, *filter(None, [env.get("PYTHONPATH")])])
    env.update(extra)
    return env


def run_module(module: str, cases: list[str], todo: list[Mutant], tmp: Path) -> list[Outcome]:
    t0 = time.perf_counter()
    code, out = _pytest(cases, _env({}), 1800.0)
    base_s = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"{module}: the replay tests fail without a mutation:\n{out[-3000:]}")
    timeout = 3.0 * base_s + 60.0
    results = []
    for m in todo:
        src = tmp / f"{module}.{m.index}.py"
        src.write_text(m.source)
        mark = tmp / f"{module}.{m.index}.loaded"
        env = _env(
            {"MASC_MUTANT": json.dumps({"module": module, "source": str(src), "mark": str(mark)})}
        )
        t1 = time.perf_counter()
        code, _ = _pytest(cases, env, timeout)
        wall = time.perf_counter() - t1
        if code is None:
            status = "timeout"
        elif not mark.exists():
            status = "not-loaded"
        else:
            status = "survived" if code == 0 else "killed"
        results.append(Outcome(m, status, wall))
        print(f"  {status:9s} {wall:5.1f} s  {m.describe()}", flush=True)
    return results


@dataclass
class ModuleResult:
    module: str
    candidates: int
    equivalent: int
    outcomes: list[Outcome]

    @property
    def run(self) -> int:
        return sum(o.status != "not-loaded" for o in self.outcomes)

    @property
    def killed(self) -> int:
        return sum(o.status in ("killed", "timeout") for o in self.outcomes)

    @property
    def survivors(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.status == "survived"]

    @property
    def rate(self) -> float:
        return self.killed / self.run if self.run else 0.0


def report(results: list[ModuleResult]) -> str:
    lines = [
        f"{'module':32s} {'candidates':>10s} {'equivalent':>10s} {'mutants':>7s} {'killed':>6s} "
        f"{'survived':>8s} {'rate':>6s}"
    ]
    for r in results:
        lines.append(
            f"{r.module:32s} {r.candidates:10d} {r.equivalent:10d} {r.run:7d} {r.killed:6d} "
            f"{len(r.survivors):8d} {100 * r.rate:5.0f} %"
        )
        for o in r.survivors:
            lines.append(
                f"    survived: line {o.mutant.line}: {o.mutant.before}  ->  {o.mutant.after}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mutate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--module", action="append", help="only this module (repeatable)")
    ap.add_argument("--per-module", type=int, default=20, help="mutants per module (20)")
    ap.add_argument("--list", action="store_true", help="print the mutants and exit")
    ap.add_argument(
        "--equivalents",
        action="store_true",
        help="run the declared equivalents instead: each should survive",
    )
    ap.add_argument("--json", type=Path, help="also write the results here")
    a = ap.parse_args(argv)
    mods = case_modules()
    chosen = a.module or sorted(mods)
    for m in chosen:
        if m not in mods:
            raise SystemExit(f"no replay case replays {m}; known: {sorted(mods)}")
    stale = [(m, d) for m in chosen for d in stale_declarations(m)]
    for m, d in stale:
        print(f"stale equivalence declaration in {m} (no such mutant): {d[0]}  ->  {d[1]}")

    def todo(module: str) -> list[Mutant]:
        if a.equivalents:
            return [x for x in candidates(module) if equivalent(x) is not None]
        return mutants(module, a.per_module)

    if a.list:
        for m in chosen:
            ms = todo(m)
            print(f"{m}: {len(ms)} of {len(candidates(m))} candidates")
            for x in ms:
                why = equivalent(x)
                print("  " + x.describe() + (f"   [equivalent: {why}]" if why else ""))
        return 0
    results = []
    with tempfile.TemporaryDirectory(prefix="masc-mutants-") as tmp:
        for m in chosen:
            print(f"{m} (cases {', '.join(mods[m])}):", flush=True)
            cands = candidates(m)
            n_eq = sum(equivalent(x) is not None for x in cands)
            results.append(
                ModuleResult(m, len(cands), n_eq, run_module(m, mods[m], todo(m), Path(tmp)))
            )
    print()
    print(report(results))
    if a.json:
        a.json.write_text(
            json.dumps(
                [
                    {
                        "module": r.module,
                        "candidates": r.candidates,
                        "equivalent": r.equivalent,
                        "mutants": r.run,
                        "killed": r.killed,
                        "survived": [o.mutant.describe() for o in r.survivors],
                    }
                    for r in results
                ],
                indent=2,
            )
        )
    if a.equivalents:
        wrong = [o for r in results for o in r.outcomes if o.status != "survived"]
        for o in wrong:
            print(f"declared equivalent but {o.status}: {o.mutant.describe()}")
        return 1 if wrong else 0
    return 0 if all(r.rate >= 0.9 for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
