# Simulated participant (services/participant). Validated by services/participant/params.py.
# Units in key names. Every value names its source; "assumed" marks a choice of this project where
# no published figure applies (docs/participant.md discusses each sub-model).
# The eye sub-model's parameters live in config/workload.yaml, section `eyes`.

driver:
  # --- the start of a trial (spec section 1: the pedal is pressed once to start) ---
  # Told to start, the participant presses the pedal after about a second (assumed).
  pedal_delay_s: 1.0
  # --- perception of the driving display ---
  # Visual-motor latency of a driver's steering response: effective time delay of the crossover
  # model 0.1-0.3 s (McRuer & Jex 1967, IEEE Trans HFE 8:231; McRuer et al. 1977, Hum Factors
  # 19:381). 0.2 s is the middle of that band.
  perception_delay_s: 0.2
  # Extra latency at full load: cognitive load lengthens brake/steer reaction times by ~0.1-0.2 s
  # (Horrey & Wickens 2006 meta-analysis, Hum Factors 48:196).
  perception_delay_load_s: 0.12
  # --- two-point visual control (Salvucci & Gray 2004, Perception 33:1233) ---
  # Near region ~8 m ahead (Salvucci & Gray 2004; Neumann & Deml 2011, LNCS 6777:493). Far point:
  # Salvucci & Gray allow the vanishing point, the tangent point or a lead car; tangent-point
  # fixations lead the vehicle by ~1-2 s (Land & Lee 1994, Nature 369:742). 1.8 s here (Neumann &
  # Deml found 0.9 s on a passenger-car highway; shorter far points left this truck's loop, with
  # the arm's activation lag, without damping at 22.5 m/s, docs/participant.md "Tuning").
  near_point_m: 8.0
  far_point_time_s: 1.8
  far_point_min_m: 10.0
  # Control law (Salvucci 2006, Hum Factors 48:362, Eq. 1):
  #   d(phi) = k_far d(theta_far) + k_near d(theta_near) + k_I min(theta_near, theta_nmax) dt
  # with k_far 16, k_near 4, k_I 3, theta_nmax 0.07 rad, phi the steering-wheel angle of a
  # passenger car.
  # k_near 2 (half of Salvucci's 4) and k_I 2 (Salvucci's 3): tuned here, see docs/participant.md
  # "Tuning".
  k_far: 16.0
  k_near: 2.0
  k_integral_per_s: 2.0
  # Salvucci 2006 bounds the integral input at 0.07 rad (during a lane change around an obstacle
  # the whole update, the integral included, is multiplied by avoid_gain_boost below).
  theta_near_max_rad: 0.07
  # phi above is the hand-wheel angle of a passenger car; converted to a road-wheel angle with a
  # typical passenger-car ratio (15-18:1, assumed 16) and then to this wheel's hand-wheel angle with
  # the testbed's ratio (config/steering.yaml).
  reference_steering_ratio: 16.0
  # Gain adaptation (crossover model, McRuer & Jex 1967): a human operator sets its gain so that
  # the open-loop crossover frequency stays about constant: inversely to the vehicle's yaw gain
  # (proportional to speed) and lower when the effective delay grows (half a display frame of
  # sample-and-hold). gain = gain_scale * (ref_speed / speed) * delay / (delay + frame / 2).
  # Salvucci's gains (fitted on a passenger car) with this 3.3 m wheelbase truck, the G29 arm loop
  # and a 0.2 s delay are unstable; gain_scale 0.45 at 12.5 m/s was tuned here (docs/participant.md
  # "Tuning": driver alone, lane error ~0.1 m at 12.5 m/s and 20 Hz).
  gain_scale: 0.45
  gain_ref_speed_mps: 12.5
  gain_min_speed_mps: 5.0
  # The intended wheel angle relaxes towards the felt wheel angle with this time constant: the
  # arm's set point follows a wheel it is not actively correcting (assumed; adaptation of the
  # reflexive set point, Abbink, Mulder & Boer 2012, Cogn Tech Work 14:19). Not during a lane
  # change around an obstacle: there it holds its plan against a disagreeing autonomy. 6 s is
  # calibrated (was 4 s): it sets, with the grip, the torque held against the autonomy in lane
  # keeping (24 trials: 4 s 0.27-0.30 Nm, 6 s 0.33 Nm, 8 s 0.38 Nm with the lane error up to
  # 0.39 m; docs/participant.md "Calibration").
  intention_relax_s: 6.0
  # Fastest steering: emergency steering reaches hand-wheel rates of several hundred to ~1000
  # deg/s on passenger cars (Breuer 1998, SAE 980139; assumed 900 deg/s), i.e. ~1 rad/s at the
  # road wheel with a 16:1 ratio. Spreads the correction after a glance away over a few steps.
  max_road_wheel_rate_radps: 1.0
  # --- neuromuscular arm: tau_h = K (theta_intended - theta) - B theta' + noise ---
  # Arm stiffness on a hand wheel: a few Nm/rad relaxed, up to tens of Nm/rad co-contracted
  # (Pick & Cole 2006, J Biomech Eng 128:689; Pick & Cole 2008, Vehicle Syst Dyn 46:21). An active
  # grip: a softer arm lets the G29's inertia and friction lag the intention so much that the
  # visual loop oscillates (docs/participant.md "Tuning"). 30 Nm/rad is calibrated (was 17): it
  # sets how much torque the participant holds against the autonomy, in lane keeping (people
  # 0.36 Nm in the calibration condition) and beside an obstacle (1.49 Nm); eased while the eyes
  # are off the road (off_road_stiffness_scale below), it no longer costs lane keeping
  # (docs/participant.md "Calibration").
  arm_stiffness_nm_per_rad: 30.0
  # Co-contraction stiffens the arm under load and time pressure (Pick & Cole 2008): +40% at load 1.
  arm_stiffness_load_gain: 0.4
  # Upper bound of the arm's stiffness with bracing and load (assumed; the wheel's impedance
  # message accepts up to 200 Nm/rad): binds only for the stiffest individuals under load.
  arm_stiffness_max_nm_per_rad: 160.0
  # Intrinsic arm damping. The wheel evaluates it with the stiffness at 1 kHz (no delay, see
  # schemas.HumanTorque): 0.3 Nm s/rad (tuned here with a 10 Nm/rad arm) damps the wheel-arm
  # mode at sqrt(K/J) ~ 3 Hz to zeta ~0.4 with the G29 rim (0.03 kg m^2, 0.1 Nm s/rad; with the
  # calibrated 17 Nm/rad: ~3.8 Hz, zeta ~0.3); 0.12 left it ringing (zeta 0.2); 0.6 slowed the
  # wheel the NMPC turns so much that its servo model no longer held and the car
  # weaved (lane error 2.4 m vs 1.0 m with the NMPC, track 2; docs/participant.md).
  arm_damping_nm_s_per_rad: 0.3
  # Muscle excitation and activation dynamics: the arm's equilibrium follows the intended angle
  # through two first-order lags of this time constant each (tens of ms, Winters & Stark 1985;
  # 40 ms assumed, it also smooths the steps of the intended angle at each percept).
  activation_lag_s: 0.04
  torque_max_nm: 5.0                   # strength bound of a seated driver on a small wheel (assumed)
  # Motor noise: signal-dependent noise (Harris & Wolpert 1998, Nature 394:780) plus a floor,
  # low-pass (Ornstein-Uhlenbeck) with the time constant of arm force fluctuations (assumed).
  motor_noise_nm: 0.03
  motor_noise_fraction: 0.08           # SD as a fraction of |commanded torque|
  motor_noise_load_gain: 1.5           # noise x (1 + gain * load) (assumed)
  motor_noise_tau_s: 0.25
  # --- obstacles: seen on the display within the preview distance, avoided by a lane change ---
  # Obstacles come into view (and into the plan) this far ahead: 4 s at 22.5 m/s (assumed;
  # the preview driver of config/driver.yaml uses 70 m at lower speeds).
  obstacle_preview_m: 90.0
  # Obstacle radius 0.6 + half width 1.1 + margin 1.9 m. Calibrated (was a 1.5 m margin): the
  # wider berth is held against the autonomy, whose plan passes closer (deviation under emergency
  # 2.41 m -> 2.55 m, people 2.41 m; avoidance torque 1.09 -> 1.21 Nm; docs/participant.md).
  avoid_offset_m: 3.6
  avoid_ramp_in_m: 60.0
  avoid_hold_after_m: 8.0
  avoid_ramp_out_m: 35.0
  # Evasive steering is faster and larger than lane-keeping corrections (Breuer 1998, SAE 980139;
  # Markkula et al. 2014, Transp Res F 27): the steering gain is multiplied by this factor during
  # the lane change around a seen obstacle (tuned here with the bracing below; docs/participant.md
  # "Tuning": 1.5-2.0 overshot the lane change at 12.5 m/s).
  avoid_gain_boost: 1.2
  # Bracing: co-contraction during the evasive manoeuvre multiplies the arm's stiffness by this
  # (co-contracted arms reach tens of Nm/rad, Pick & Cole 2006/2008; x4 = 40 Nm/rad, tuned here:
  # unbraced, the wheel settled between its set point and a centring autonomy's and the car
  # reached the barrel 1-2 m off the centre line at 22.5 m/s; x9 made the car weave); the damping
  # grows with the square root (same damping ratio). In and out through this lag (assumed).
  # x3 with the calibrated 30 Nm/rad arm (90 Nm/rad braced).
  evasive_stiffness_scale: 3.0
  brace_lag_s: 0.15
  # The grip eased while the eyes are off the road (no evasive manoeuvre under way): the arm's
  # stiffness times this, through the bracing lag (1: it does not ease). Calibrated at 0.5: a
  # stiff grip holds a drifting wheel while the eyes are away; eased, the autonomy keeps the lane
  # meanwhile (24 trials with the arm at 30 Nm/rad: lane error 0.39 -> 0.33 m; x0.25-0.4 lowered
  # the lane-keeping torque below people's; docs/participant.md "Calibration").
  off_road_stiffness_scale: 0.5
  # Start-of-trial pedal press (spec section 1: pedal pressed once to start a trial).
  pedal_press_at_s: 0.3
  pedal_hold_s: 0.3

attention:
  # Orienting to the surveillance alert: simple auditory reaction time ~0.25-0.35 s (Welford 1980;
  # Card, Moran & Newell 1983 perceptual + cognitive cycle), longer under load.
  alert_latency_s: 0.3
  alert_latency_load_s: 0.2
  # Eye-head gaze shift to a screen ~40 deg away: ~0.2 s until the eyes settle (Freedman 2008,
  # Biol Cybern 98:463); no information is taken in from either screen meanwhile.
  gaze_shift_s: 0.2
  # Longest glance away from the road at the reference speed: in-vehicle glances last mostly
  # 0.8-1.6 s, rarely above 2 s (Wierwille 1993, in Automotive Ergonomics; NHTSA 2013 visual-manual
  # guidelines: 2 s). Senders et al. 1967 (occlusion): tolerated time off the road falls as speed
  # rises -> scaled by ref_speed / speed, bounded below.
  max_off_road_s: 1.8
  off_road_ref_speed_mps: 15.0
  min_off_road_s: 0.9
  # Without time pressure the glance is shorter and interleaved with road glances (assumed;
  # time-sharing strategy of Horrey & Wickens 2007, Hum Factors 49:1001).
  relaxed_glance_s: 0.9
  # Shortest road glance between two glances away: drivers return to the road for ~1 s or more
  # between in-vehicle glances (Wierwille 1993; Horrey & Wickens 2007).
  min_road_glance_s: 1.2
  hurried_road_glance_s: 0.8           # at high time pressure (assumed)
  # Keep the eyes on the road (no glance away; a glance under way is cut short) from this long
  # before the lane change around an obstacle it has seen begins until the car is in the offset
  # lane (this share of the ramp into it, which world.track.lane_change_offset completes at 0.8),
  # or while its own lateral error from the path it means to drive is large (SEEV value of the
  # driving task, Wickens et al. 2003; assumed values). In the offset lane beside the obstacle
  # the time-to-tolerance rule below decides, as on the centre line: keeping the eyes on the
  # road until past the obstacle cost one image set per obstacle at 12.5 m/s (a 6.5 s answer
  # window inside a 7 s no-look span), where people answered 91 % of the sets
  # (docs/participant.md "Calibration"). While looking away it knows where the obstacle is from
  # its last look and the time since (the car's speed from the display). 1.0 s before the lane
  # change (calibrated; 1.5 s lost image sets whose window ended in the no-look span).
  # The lateral tolerance is the margin this 2.18 m wide truck has in a standard 3.5-3.75 m
  # lane, (3.65 - 2.18) / 2 ~ 0.75 m: participants were told to follow the centre line of a road
  # much wider than a lane. Calibrated at 0.7 m: 1.5 m let the car drift during glances (lane-
  # keeping error 0.38 m, people 0.28 m); 0.8 m with the calibrated arm gave 0.33-0.34 m
  # (docs/participant.md).
  defer_before_lane_change_s: 1.0
  defer_lane_change_share: 0.8
  defer_lateral_error_m: 0.7
  # Occlusion strategy (Godthelp, Milgram & Blaauw 1984, Hum Factors 26:257): drivers look away
  # only while the time to line crossing (TLC) leaves room for the glance, and look back with a
  # time margin left. Here the "line" is its own lateral tolerance above; a glance starts only
  # when TLC exceeds the glance plus this margin, and a glance under way ends when TLC reaches
  # it (margin assumed).
  tlc_margin_s: 1.0

surveillance:
  # Time on the surveillance screen needed to judge a 2x2 image set: a few fixations of ~0.3 s
  # (Rayner 2009, Q J Exp Psychol 62:1457) per image, more at higher difficulty (smaller, less
  # contrasted threat among more clutter; Wolfe 1998 search slopes). Log-normal across sets.
  # 0.2 s base (one short fixation) is calibrated (was 0.35 s): shorter glances away kept the lane
  # and answered more sets (24 trials: 0.35 s -> 0.2 s: lane error 0.33 -> 0.31 m, accuracy
  # 84.6 -> 87.2 %; docs/participant.md "Calibration").
  inspect_base_s: 0.2
  inspect_difficulty_s: 0.5
  inspect_load_gain: 0.35              # slower search under load (assumed)
  inspect_log_sd: 0.3
  # Choosing and pressing the paddle after the decision: ~0.2-0.3 s (choice reaction motor
  # component, Card, Moran & Newell 1983). The paddle is held this long.
  motor_time_s: 0.25
  press_hold_s: 0.15
  # Speed-accuracy trade-off (Wickelgren 1977, Acta Psychol 41:67): d'(t) = d'max (1 - exp(-(t -
  # t0)/tau)) for inspection time t > t0; d'max falls from easy to hard stimuli (ends calibrated:
  # people answered 91 % of the sets correctly in the calibration condition).
  dprime_easy: 7.0
  dprime_hard: 4.5
  sat_intercept_s: 0.15
  sat_tau_s: 0.25
  criterion: 0.0                       # unbiased observer (assumed)
  lapse_rate: 0.01                     # occasional wrong paddle (assumed)
  # The answer window is learnt from experience: prior before any set timed out, then the observed
  # window; forgotten towards the prior when no set times out (assumed).
  window_prior_s: 4.0
  window_forget_s: 120.0
  deadline_margin_s: 0.25

load:
  # Experienced load (0..1) follows the momentary demand with a first-order lag (assumed; the
  # estimator's 4 s window and the published 1 s smoothing are of the same order).
  tau_s: 3.0
  # Demand as time required over time available (time-line analysis: Parks & Boucek 1989, in
  # Applications of Human Performance Models to System Design), summed over tasks:
  driving_base: 0.15                   # lane keeping on an empty road (assumed)
  lateral_error_per_m: 0.12            # its own perceived lateral error
  frame_interval_per_s: 1.0            # a choppy display (2.5 Hz: 0.4 s frames) adds 0.4 (assumed)
  speed_per_mps: 0.008                 # 22.5 m/s adds 0.18 (assumed)
  effort_per_nm: 0.08                  # torque it applies
  surveillance_gain: 0.9               # x (expected judge time / answer window) while a set is up
  looking_away_gain: 0.15              # while its eyes are off the road (assumed)

surveys:
  # NASA-TLX (Hart & Staveland 1988): six subscales 0..100 in steps of 5; raw TLX = their mean
  # (Hart 2006, Proc HFES 50:904). Each subscale = base + sum(gain * experienced quantity) +
  # individual bias + noise, clipped to 0..100. Quantities (means over the trial): load (0..1),
  # time pressure (0..1), torque |tau_h| (Nm), lane error (m), surveillance misses (fraction of the
  # sets it saw), obstacles hit (count), disagreement (Nm of torque against the wheel's motion).
  tlx_noise_sd: 7.0                    # within-person rating noise (assumed)
  mental: {base: 5.0, load: 28.0, time_pressure: 10.0}
  physical: {base: 3.0, torque_nm: 10.0, disagreement_nm: 8.0}
  temporal: {base: 5.0, time_pressure: 30.0, load: 8.0}
  performance: {base: 5.0, lane_error_m: 15.0, miss_fraction: 40.0, obstacles_hit: 15.0}
  effort: {base: 5.0, load: 24.0, torque_nm: 8.0}
  frustration: {base: 3.0, disagreement_nm: 15.0, miss_fraction: 25.0, obstacles_hit: 15.0}
  # Ranges and steps of every scale are the survey definitions a person answers too
  # (schemas/survey.py): TLX 0..100 in 5s, workload 0..20, trust 1..7.
  # Uni-dimensional workload scale: raw TLX / 100 * 20 with its own noise, on the scale's steps.
  workload_noise_sd: 1.4
  # Uni-dimensional trust scale (Muir & Moray 1996): base + individual propensity - gains *
  # experienced disagreement, lane error and obstacles hit, + noise.
  trust_base: 5.5
  trust_disagreement_per_nm: -2.5
  trust_lane_error_per_m: -1.2
  trust_obstacle_hit: -0.6
  trust_noise_sd: 0.5

# Individual differences: each participant draws these from its population (normal, clipped),
# seeded by its participant seed. Scales multiply the values above. `eyes` overrides the eye
# model's population (config/workload.yaml `eyes`).
populations:
  default:
    perception_delay_s: {mean: 0.20, sd: 0.03, min: 0.12, max: 0.35}
    steering_gain_scale: {mean: 1.0, sd: 0.12, min: 0.6, max: 1.5}
    arm_stiffness_scale: {mean: 1.0, sd: 0.2, min: 0.5, max: 2.0}
    motor_noise_scale: {mean: 1.0, sd: 0.25, min: 0.4, max: 2.5}
    inspect_time_scale: {mean: 1.0, sd: 0.15, min: 0.6, max: 1.8}
    dprime_scale: {mean: 1.0, sd: 0.15, min: 0.5, max: 1.5}
    off_road_scale: {mean: 1.0, sd: 0.15, min: 0.6, max: 1.5}
    tlx_bias: {mean: 0.0, sd: 8.0, min: -25.0, max: 25.0}
    trust_propensity: {mean: 0.0, sd: 0.6, min: -2.0, max: 2.0}
    # the reference studies recruited students and staff (assumed: young adults)
    age_years: {mean: 24.0, sd: 4.0, min: 18.0, max: 40.0}
    driving_years: {mean: 6.0, sd: 3.0, min: 1.0, max: 20.0}
    eyes: {}
  # Novices: slower, noisier steering and longer glances away (Mourant & Rockwell 1972, Hum
  # Factors 14:325; Chapman & Underwood 1998); assumed magnitudes.
  novice:
    perception_delay_s: {mean: 0.25, sd: 0.04, min: 0.15, max: 0.40}
    steering_gain_scale: {mean: 0.85, sd: 0.15, min: 0.5, max: 1.4}
    arm_stiffness_scale: {mean: 1.2, sd: 0.25, min: 0.5, max: 2.2}
    motor_noise_scale: {mean: 1.5, sd: 0.35, min: 0.6, max: 3.0}
    inspect_time_scale: {mean: 1.05, sd: 0.15, min: 0.6, max: 1.8}
    dprime_scale: {mean: 0.95, sd: 0.15, min: 0.5, max: 1.5}
    off_road_scale: {mean: 1.2, sd: 0.2, min: 0.7, max: 1.8}
    tlx_bias: {mean: 5.0, sd: 9.0, min: -25.0, max: 30.0}
    trust_propensity: {mean: 0.2, sd: 0.7, min: -2.0, max: 2.0}
    age_years: {mean: 19.0, sd: 1.5, min: 17.0, max: 25.0}
    driving_years: {mean: 1.0, sd: 0.5, min: 0.0, max: 2.0}
    eyes: {}
  # Older drivers (65+): slower processing and search (Salthouse 1996, Psychol Rev 103:403),
  # shorter tolerated glances away, smaller pupils and TEPR (Winn et al. 1994; Piquado et al. 2010,
  # Psychophysiology 47:560); assumed magnitudes.
  older:
    perception_delay_s: {mean: 0.27, sd: 0.04, min: 0.15, max: 0.45}
    steering_gain_scale: {mean: 0.9, sd: 0.12, min: 0.5, max: 1.4}
    arm_stiffness_scale: {mean: 1.1, sd: 0.2, min: 0.5, max: 2.0}
    motor_noise_scale: {mean: 1.2, sd: 0.3, min: 0.5, max: 2.5}
    inspect_time_scale: {mean: 1.3, sd: 0.2, min: 0.8, max: 2.2}
    dprime_scale: {mean: 0.85, sd: 0.15, min: 0.4, max: 1.4}
    off_road_scale: {mean: 0.85, sd: 0.12, min: 0.5, max: 1.3}
    tlx_bias: {mean: 0.0, sd: 9.0, min: -25.0, max: 25.0}
    trust_propensity: {mean: 0.4, sd: 0.6, min: -2.0, max: 2.0}
    age_years: {mean: 71.0, sd: 4.0, min: 65.0, max: 85.0}
    driving_years: {mean: 45.0, sd: 8.0, min: 20.0, max: 65.0}
    eyes:
      baseline_pupil_mm: {mean: 3.3, sd: 0.6, min: 2.0, max: 6.0}
      tepr_gain_mm: {mean: 0.3, sd: 0.1, min: 0.03, max: 0.8}
