# NMPC planner of the autonomy (services/autonomy/nmpc.py). Spec section 3 unless stated otherwise.

backend: ipopt        # ipopt (CasADi nlpsol, MUMPS) | acados (SQP + HPIPM, generated C code)
cost: exp3-5          # exp1 (Eq. 3.3) | exp2 (Eq. 3.5) | exp3-5 (Eq. 4.1 / 4.4)

vehicle:              # published 3-DoF HMMWV parameters (VehicleModels.jl, spec section 3)
  m_kg: 2688.7
  izz_kgm2: 4110.1
  la_m: 1.5775        # CoG to front axle
  lb_m: 1.7245        # CoG to rear axle
  fzf0_n: 13680.0     # static front axle load
  fzr0_n: 12696.0     # static rear axle load
  kzx_kg: 705.0       # longitudinal load transfer, N per m/s^2
  kzyr_kg: 1040.0     # lateral load transfer at the rear axle, N per m/s^2

tyre:
  # pacejka: Magic-Formula lateral force per axle at the axle load (published coefficients);
  # linear: the published linear cornering stiffnesses.
  model: pacejka
  fz0_n: 35000.0
  pcy1: 1.5874
  pdy1: 0.73957
  pdy2: -0.075004
  pey1: 0.37562
  pey2: -0.069325
  pey3: 0.29168
  pky1: -10.289
  pky2: 3.3343
  phy1: 0.0056509
  phy2: -0.0020257
  pvy1: 0.015216
  pvy2: -0.010365
  caf_n_per_rad: -84138.0
  car_n_per_rad: -78126.0
  # Project choices (not published): slip angles use sqrt(u^2 + eps^2) so that the model stays
  # finite and integrable near standstill (u >= 0.01 m/s); sign(alpha) in the E factor is smoothed
  # as alpha / sqrt(alpha^2 + sign_eps^2).
  slip_speed_eps_mps: 1.0
  sign_eps_rad: 0.001

servo:
  # The steering servo between the plan's angle delta_a and the road-wheel angle the tyres see:
  # the arbiter's PID (spec gains), the wheel gateway's envelope, the force-feedback wheel and the
  # vehicle's steering actuator. second-order: delta'' = wn^2 (delta_a - delta) - 2 zeta wn delta';
  # none: the tyres see delta_a at once (the model as printed in spec section 3).
  # Measured: least-squares fit of the in-process arbiter + wheel gateway + vehicle cores, hands-off,
  # to 120 s of NMPC-like ramps (<= 5 deg/s, levels within +-4 deg), seeds 0, 1, 2, with the PID's
  # integral reset at zero crossings (config/arbiter.yaml): wn 5.70 / 5.59 / 5.86 rad/s, zeta
  # 0.504 / 0.494 / 0.524, residual 2.0 mrad rms on a 37 mrad rms signal (a first-order lag fits
  # worse: tau 0.18 s, 2.9-3.2 mrad rms). Without the reset the chain was slower (wn 4.67-5.07,
  # residual 3.3-3.7 mrad: the integral's wind-up). The rest is the wheel's Coulomb friction
  # (stick-slip of ~0.2 deg). Re-measure after changing the PID, the wheel or the steering:
  # `.venv/bin/python -m masc.lab.servo_id`.
  model: second-order
  wn_radps: 5.72
  zeta: 0.51

limits:
  delta_max_rad: 0.5235987755982988    # +-30 deg road-wheel angle
  # +-5 deg/s steering rate as published. Slow, but enough here: the reference tracks need at most
  # ~1.5 deg/s at 22.5 m/s (minimum radius ~150 m, clothoids >= 20 m).
  gamma_max_radps: 0.08726646259971647
  jerk_max_mps3: 5.0
  u_min_mps: 0.01
  u_max_mps: 29.0
  # a_x,max(u) = c3 u^3 + c2 u^2 + c1 u + c0 ; a_x,min(u) likewise (published cubic fits)
  ax_max_coef: [-0.000128015, 0.00858619, -0.225657, 3.08283]
  ax_min_coef: [-0.000138537, 0.00684703, -0.120391, -3.55887]

soft_load:            # a = Fz_min + 3 Fz_off = 1300 N, b = Fz_off = 100 N
  fz_min_n: 1000.0
  fz_off_n: 100.0

horizon:
  # distance: T_p = distance_m / max(u, speed_floor_mps), clipped to [t_min_s, t_max_s]
  # time: T_p = time_s.  (exp1 always optimises T_p itself, see docs/autonomy_nmpc.md.)
  mode: distance
  distance_m: 100.0   # Experiment 1
  speed_floor_mps: 5.0
  t_min_s: 3.5        # >= the 3 s control horizon, with margin for latency (project choice)
  t_max_s: 8.0        # keeps the RK4 step stable at low speed (project choice)
  time_s: 6.0
  n_intervals: 40     # multiple-shooting intervals (project choice)
  rk4_substeps: 4     # RK4 steps per interval of the plant used by the checks and benchmark
  # A solution that ran more than refine_along_m along the track from the guess its node
  # references came from is re-anchored and re-solved, at most refine_max times (project choice).
  refine_along_m: 2.0
  refine_max: 2

weights:
  exp1:               # Eq. 3.3: w1 T_p + w2 (y_ref-y)^2 + w3 gamma^2 + w4 J_x^2 + w5 tyre-load
    w1: 0.05
    w2: 2.0
    w3: 0.9
    w4: 0.2
    w5: 0.001
  exp2:               # Eq. 3.5: w1 (y_ref-y)^2 + w2 gamma^2 + w3 tyre-load
    w1: 10.0
    w2: 1.5
    w3: 0.001
    speed_mps: 15.0   # Experiment 2's constant speed
    # Project addition: Eq. 3.5 has no longitudinal term (the experiment held the speed), so the
    # speed is held by (u - speed)^2 and J_x regularised; see docs/autonomy_nmpc.md.
    speed_weight: 1.0
    jerk_weight: 0.2
  exp3-5:             # Eq. 4.1: -w1 progress(t_P) + w2 (y_ref-y)^2 + w3 gamma^2 + w4 J_x^2 + w5 load
    w1: 0.2
    w2: 10.0
    w3: 2.4
    w4: 1.2
    w5: 5.0

plan_dt_s: 0.05       # sampling of the published plan (project choice)
timeout_s: 0.5        # wall-clock budget of one solve (dissertation's max 0.57 s); beyond -> failed

ipopt:
  max_iter: 200
  tol: 1.0e-5
  acceptable_tol: 1.0e-4
  mu_init_warm: 1.0e-5    # barrier parameter on a warm start (project tuning: 2-6 iterations)
  warm_start_multipliers: true
  jit: false          # compile the NLP functions to C with the system compiler (slow first build)
  jit_flags: "-O2"

acados:
  cache_dir: null     # null -> <system temp>/masc_acados ; generated code and libraries go here
  nlp_solver: SQP     # SQP (iterate to tolerance) | SQP_RTI (one iteration per solve)
  qp_solver: PARTIAL_CONDENSING_HPIPM
  hessian: EXACT      # EXACT (with regularisation) | GAUSS_NEWTON
  regularize: PROJECT
  max_iter: 50
  tol_stat: 1.0e-3    # stationarity (costs are O(100) here; 1e-4 stalls the QP at max iterations)
  tol: 1.0e-3         # equality, inequality and complementarity (1e-4 stalls likewise)
  levenberg_marquardt: 0.01
  globalization: FIXED_STEP   # FIXED_STEP (full SQP steps) | MERIT_BACKTRACKING
  # The QP (docs/autonomy_nmpc.md, "Backends"): the 40 stages partially condensed into 8 blocks
  # and HPIPM warm-started from its last iterate. Measured on two exp5 trials: HPIPM's time 2.24 s
  # -> 0.90 s, acados' 5.36 s -> 3.69 s, the plans deterministic (the same trial three times,
  # the same figures). null: no condensing (one block per stage).
  qp_cond_n: 8
  hpipm_mode: BALANCE   # BALANCE | SPEED | SPEED_ABS | ROBUST (SPEED: more failed solves here)
  qp_warm_start: 1      # 0 cold | 1 primal | 2 primal and dual
  # C flags of the generated solver (its CasADi functions and solver file; the template's
  # default is -O2). -O3 keeps IEEE semantics (no -ffast-math, no -march): the same solutions
  # bit for bit, the linearisation about a tenth faster (docs/autonomy_nmpc.md, "Backends").
  compile_flags: "-O3"

receding:             # receding-horizon executor (services/autonomy/receding.py)
  control_horizon_s: 3.0      # first 3 s of each solution kept and executed (dissertation)
  replan_period_s: 0.0        # 0: start the next solve as soon as the last one ends; or e.g. 0.22
  latency_mode: emulated      # emulated (deterministic, lockstep/in-process) | threaded (real time)
  # emulated latency: fixed (latency_s) | samples (drawn from latency_samples_s, seeded) |
  # measured (the solve's own measured time; not deterministic)
  latency_source: fixed
  latency_s: 0.22             # the dissertation's median update time
  latency_samples_s: [0.22]
  latency_seed: 0
  timeout_s: 0.6              # a solve not back within this is abandoned (dissertation max 0.57 s)
  safe_stop_ax_mps2: -2.5     # safe-stop deceleration, never below a_x,min(u) (project choice)
  safe_stop_hold_s: 1.0       # the safe-stop plan runs on this long after standstill
