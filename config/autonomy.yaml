# Autonomy service (services/autonomy): planner selection, replanning and the geometric fallback.
# Planner when `--autonomy` is not given: the NMPC (issue 3). With the steering servo (PID + wheel
# + steering actuator) in its prediction model it completes all six tracks hands-off at 0.06-0.09 m
# lane-keeping error (docs/autonomy_nmpc.md); `--autonomy geometric` is the fallback.
default: nmpc
replan_period_s: 0.1          # geometric planner: replans at 10 Hz
plan_dt_s: 0.05               # plan sample spacing
horizon_s: 4.0                # plan length (covers the 3 s control horizon of the dissertation)
nmpc_latency_compensation_s: -1.0   # predict the state this far ahead before each solve;
                              # -1: the executor's latency (config/nmpc.yaml receding: the fixed
                              # emulated latency_s, or the shortest recent measured one in real
                              # time); see AutonomyCore._latency_ahead
nmpc_tick_s: 0.02             # NMPC: how often the executor checks for a finished solve
nmpc_predict_step_s: 0.01     # NMPC: step of the latency-compensation prediction (the plant's 10 ms)
gamma_max_deg_s: 5.0          # normalising bound of the road-wheel steering rate for gamma_hat
                              # (Eq. 4.3): the published steering-rate bound of the model
                              # (spec section 3, +-5 deg/s); see docs/autonomy.md
geometric:
  wheelbase_m: 3.302          # la + lb (spec section 3, VehicleModels.jl)
  lookahead_time_s: 0.8       # pure-pursuit look-ahead distance = max(min, time * speed)
  lookahead_min_m: 7.0
  lat_accel_max_mps2: 2.0     # comfort limit for the speed profile (about 0.2 g)
  accel_max_mps2: 1.2         # below a_x,max(u) of the spec's polynomial at every speed
  decel_max_mps2: 2.0         # well within a_x,min(u)
  preview_m: 120.0            # curvature preview for the speed profile
  road_wheel_limit_deg: 30.0
