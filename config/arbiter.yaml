# Control consolidation (spec section 2).
tau_h_max_nm: 1.7          # Eq. 3.1: tau_hat = tau_h / tau_h_max
pid:                       # spec section 1, "autonomy torque": PID on delta_a - delta_c (rad)
  kp_nm_per_rad: 5.5
  ki_nm_per_rad_s: 3.0
  kd_nm_s_per_rad: 0.13
  # Anti-windup clamp on the error integral (project choice): at the motor's limit, Ki x I <=
  # tau_a_limit (2.5 / 3.0 rad s); the reset below drops what winds up. The earlier 0.2 rad s
  # (I <= 0.6 Nm) capped the torque a person meets when holding the car beside an obstacle at
  # about half of people's (docs/participant.md "Calibration").
  integral_limit_rad_s: 0.833
  derivative_filter_s: 0.02       # first-order filter on the derivative term (project choice)
  # none | zero-crossing: the integral restarts at 0 when the error changes sign (a Clegg-type
  # reset, project choice): what winds up while a person holds the car off the autonomy's path
  # is dropped once the car comes back past it.
  integral_reset: zero-crossing
tau_a_limit_nm: 2.5        # the G29's peak force-feedback torque; the wheel gateway clamps too
beta_max: 2.5              # Eq. 3.4 has no upper clamp (beta reaches ~1.9); schema bound only
# Which torque magnitude enters s2: the spec does not discuss the sign of tau_h; magnitude is the
# natural reading (beta depends on |tau_hat|).
use_torque_magnitude: true
# How the human torque enters Eq. 3.2 / 3.4 (the one deviation from the printed formula, see
# docs/autonomy.md "beta's torque input"): "lowpass" feeds the sigmoid a first-order low-pass
# of |tau_h| (of tau_h when use_torque_magnitude is false); "raw" the measured torque as printed.
# Fed the raw torque, the steep s2 sigmoid (slope 60 / 2.9 per unit tau_hat at w = 50) closes a
# loop wheel -> arm -> torque sensor -> beta -> tau_ff with a gain above one: beta swings 0.1..1
# several times a second and tau_ff buzzes. The reference smoothed w and e (1 s moving average)
# for the same kind of reason; 0.2 s keeps beta's response to a 1 Nm step within 0.3 s (0.24 s)
# (masc bench beta).
tau_h_filter:
  mode: lowpass             # lowpass | raw
  time_constant_s: 0.2
# Inputs (plan, wheel) must be healthy this long before engagement is requested, so the wheel
# gateway sees released commands first and then a single fresh rising edge (its envelope engages
# only on one).
engage_settle_s: 0.3
# After a torque-path fault the motor engages again only on a fresh driver action (the resume
# button) or the experimenter's resume (TrialConfig.reengage). A wheel missing for longer than
# this after it was engaged is such a fault (a single late wheel state is not: the autonomy torque
# is 0 meanwhile and the motor stays engaged).
wheel_lost_after_s: 0.25
# An arbiter whose first step comes later than this into a trial was restarted (it cannot know
# what the wheel went through): it waits for the resume too.
restart_grace_s: 2.0
