"""Plant speed benchmark: the vehicle core at constant speed with a steering sinusoid.

``python -m services.vehicle.bench [SECONDS]`` prints the figures; ``bench_plant()`` returns them.
Two figures: the whole core (plant + speed control + track projection + messages, as a trial runs
it) and the compiled plant alone (ten 1 ms substeps per call).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

import schemas
from masc.runtime.core import Inputs
from world.track import Segment, Track

from . import model as vm
from .core import VehicleCore
from .harness import speed_plan, wheel_state
from .params import load_vehicle_params


def bench_plant(sim_seconds: float = 20.0) -> dict:
    """Wall time and real-time factor of `sim_seconds` of driving at 15 m/s while the hand wheel
    follows 0.3 rad * sin(2 pi 0.2 t). Compilation is excluded (done before timing)."""
    speed = 15.0
    params = load_vehicle_params({"speed_control": {"initial_speed_mps": speed}})
    track = Track("bench-straight", [Segment(speed * sim_seconds + 200.0, 0.0, 0.0)])
    cfg = schemas.TrialConfig(track="1", obstacles=False)
    core = VehicleCore(cfg, params, track)
    inp = Inputs(core.inputs)
    n = round(sim_seconds / core.period_s)

    t_wall = time.perf_counter()
    for k in range(n + 1):
        t = k * core.period_s
        inp.deliver("wheel/state", wheel_state(0.3 * math.sin(2 * math.pi * 0.2 * t)), t)
        if k % 10 == 0:
            inp.deliver("autonomy/plan", speed_plan(t, lambda _t: speed), t)
        core.step(t, inp)
        inp.clear_queues()
    wall_core = time.perf_counter() - t_wall
    # Message construction of the inputs is part of the loop above but belongs to the
    # producers; measure it alone so the core's own cost can be reported too.
    t_wall = time.perf_counter()
    for k in range(n + 1):
        t = k * core.period_s
        wheel_state(0.3 * math.sin(2 * math.pi * 0.2 * t))
        if k % 10 == 0:
            speed_plan(t, lambda _t: speed)
    wall_inputs = time.perf_counter() - t_wall

    prm = vm.pack_params(params)
    y = vm.initial_state(params, 0.0, 0.0, 0.0, speed)
    out = np.zeros(vm.N_OUT)
    td = np.full(4, 50.0)
    tb = np.zeros(4)
    substeps = round(core.period_s / params.integration.step_s)
    t_wall = time.perf_counter()
    for k in range(n):
        delta = 0.1 * math.sin(2 * math.pi * 0.2 * k * core.period_s)
        vm.advance(y, delta, td, tb, prm, substeps, params.integration.step_s, out)
    wall_plant = time.perf_counter() - t_wall

    core_only = max(wall_core - wall_inputs, 1e-9)
    return {
        "sim_s": sim_seconds,
        "internal_step_s": params.integration.step_s,
        "core_wall_s": wall_core,
        "core_real_time_factor": sim_seconds / wall_core,
        "core_steps_per_s": (n + 1) / wall_core,
        "core_excluding_input_messages_real_time_factor": sim_seconds / core_only,
        "plant_wall_s": wall_plant,
        "plant_real_time_factor": sim_seconds / wall_plant,
        "plant_substeps_per_s": n * substeps / wall_plant,
        "wall_ms_per_sim_s_core": 1000.0 * wall_core / sim_seconds,
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    seconds = float(argv[0]) if argv else 20.0
    figures = bench_plant(seconds)
    print(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
