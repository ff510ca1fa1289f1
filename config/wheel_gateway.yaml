# Wheel gateway tuning (services/wheel_gateway). Units in key names; every value gives its source.
# The rules these numbers feed are described in docs/wheel_gateway.md.

envelope:
  # Per-frame bound: the rate limits see at most 20 ms (two control periods) per frame, so after a
  # stall (a late frame, a frozen process resumed) the output moves by at most one frame's step:
  # 10 Nm/s x 20 ms = 0.2 Nm up, whatever the gap.
  frame_dt_max_s: 0.02
  # A gap between frames longer than the G29 effect's length (g29.effect_length_ms) means the
  # kernel ended the effect: the wheel's torque is 0 and the envelope starts again from 0.
  output_lapse_s: 0.1
  # Absolute limit on the force-feedback torque. Logitech publishes no torque figure for the G29;
  # independent device tables and measurements give a peak of about 2.1-2.5 Nm (e.g. OpenRacing's
  # Logitech protocol table lists 2.2 Nm for the G29 and 2.5 Nm for the G25/G27 it succeeds).
  # 2.5 Nm is the upper end: the envelope never asks for more than the motor can give, and it is
  # the arbiter's own tau_a limit (config/arbiter.yaml).
  tau_ff_max_nm: 2.5
  # Rate up (magnitude growing): 0 -> max in 0.25 s. A 1 Hz lane-keeping correction of 1.5 Nm
  # amplitude has a peak slope of 2*pi*1.5 = 9.4 Nm/s, so the shared-control torque passes
  # unaltered while a step (a PID kick, a bad plan) is spread over a quarter second.
  rate_up_nm_per_s: 10.0
  # Rate down (magnitude shrinking): max -> 0 in 0.1 s. Releasing torque is the safe direction, and
  # beta (Eq. 3.2) drops steeply when the participant takes over, so the release must keep up.
  rate_down_nm_per_s: 25.0
  # Change limit over any window (the 250 ms window of opendbc's lateral torque safety). Set equal
  # to tau_ff_max_nm: a release to 0 from any value is always allowed (the params model requires
  # window_max_change_nm >= tau_ff_max_nm), while a swing through zero to the other side is spread
  # over more than 250 ms.
  window_s: 0.25
  window_max_change_nm: 2.5
  # Driver torque above which the output winds down (at rate_down). Deliberately far above the
  # shared-control torques: tau_h_max = 1.7 Nm (Eq. 3.1) and tau_max = 2 Nm (Eq. 4.3) are where
  # the adaptive schemes reach their extremes, and beta already lowers the autonomy's share as
  # |tau_h| rises. The allowance (about 2 x tau_h_max) is a backstop that never interferes with
  # the schemes under study but stops the motor fighting a person who clearly overpowers it
  # (e.g. in the non-adaptive condition, where beta stays 1).
  driver_allowance_nm: 3.5
  # Watchdog: the command older than this -> ramp to 0 and disengage. Equal to the deadline of
  # "wheel/command" in schemas/topics.py (5 periods at 100 Hz); a test checks they agree.
  command_deadline_s: 0.05

sim_wheel:
  # Rim, hub and the motor inertia reflected through the G29's helical gear train. Project
  # estimate (Logitech publishes none): an 11-inch (~280 mm) rim of ~0.7 kg at r ~0.13 m gives
  # ~0.012 kg m^2; hub, paddles and reflected rotor inertia bring it to ~0.03 kg m^2. Identify on
  # the real wheel with the free-decay test in docs/wheel_gateway.md.
  inertia_kg_m2: 0.03
  # Viscous damping of the gear train and motor back-EMF with the amplifier idle. Project
  # estimate: time constant J/b = 0.3 s, the slow coast-down of a released gear-driven wheel.
  damping_nm_s_per_rad: 0.1
  # Coulomb (dry) friction of the gears and bearings. Project estimate (a gear-driven wheel's
  # noticeable "notchy" friction is a few hundredths of a Nm at the rim).
  coulomb_friction_nm: 0.05
  # Friction is smoothed as F_c * tanh(rate / v_s) so the 1 kHz integration has no chattering.
  coulomb_smoothing_radps: 0.05
  # End stops at +-90 deg: the reference testbed's operating range (spec section 1).
  end_stop_deg: 90.0
  # End-stop spring/damper beyond +-90 deg (project choice for a firm stop). 500 Nm/rad holds the
  # largest torque expected there (2.5 Nm motor + ~5 Nm person) within 0.9 deg; the damper gives a
  # damping ratio of ~0.8 (c = 2 * 0.8 * sqrt(k J) = 6.0). A hands-free slam at the motor's peak
  # overshoots by less than 3 deg. Natural frequency 129 rad/s: stable at the 1 kHz step.
  end_stop_stiffness_nm_per_rad: 500.0
  end_stop_damping_nm_s_per_rad: 6.0
  # Internal integration rate (issue 2: 1 kHz inside each 10 ms step).
  internal_rate_hz: 1000.0
  # Largest catch-up per read (1 s at 1 kHz): after a longer stall the model jumps in time.
  max_substeps_per_read: 1000

torque_sensor:
  # The simulated shaft sensor reads the human torque (as the reference testbed's rotary sensor
  # on the shaft did) plus white noise seeded from the trial seed. 0.01 Nm is 0.1 % of the full
  # scale of a +-10 Nm rotary torque sensor, a typical accuracy class. Project estimate.
  noise_std_nm: 0.01
  # Quantisation: the 1 mNm LSB of the CAN torque frame (can.torque_lsb_nm), the path a real
  # reading takes.
  quantum_nm: 0.001

g29:
  # Explicit event device (e.g. /dev/input/by-id/usb-Logitech_G29_Driving_Force_Racing_Wheel-event-joystick);
  # null: search /dev/input for vendor:product below.
  device_path: null
  vendor_id: 0x046d      # Logitech
  product_id: 0xc24f     # G29 Driving Force Racing Wheel (PS3/PC switch position)
  # ABS_X spans the wheel's configured rotation range; the Linux hid-logitech (lg4ff) driver
  # defaults to 900 deg (+-450). If the range is changed (sysfs "range"), set it here too.
  device_range_deg: 900.0
  # Operating window published as the wheel angle: +-90 deg (spec section 1). Outside it the
  # angle saturates at the window edge.
  operating_half_range_deg: 90.0
  # Sign conventions: +angle and +torque both left (counter-clockwise seen by the driver) by the
  # project convention. Verify on the bench (docs/wheel_gateway.md) and flip here if needed.
  angle_sign: -1
  # FF_CONSTANT level 0x7fff corresponds to the motor's peak torque (see envelope.tau_ff_max_nm).
  ff_full_scale_nm: 2.5
  ff_sign: -1
  # FF_GAIN written at open (1.0 = 0xffff) so that level maps linearly to torque.
  ff_gain: 1.0
  # Finite effect duration, refreshed every 10 ms cycle: if the process freezes the motor stops
  # after 10 periods (docs/reliability: a frozen process keeps its last constant force otherwise).
  # It covers the watchdog budget (envelope.command_deadline_s 50 ms plus its ramp to zero), and
  # equals envelope.output_lapse_s: a longer gap means the effect ended.
  effect_length_ms: 100
  steer_axis: ABS_X
  # G29 pedals on Linux: ABS_Z throttle, ABS_RZ brake, ABS_Y clutch, 0..255, 255 when released.
  # The trial-start pedal is the throttle.
  pedal_axis: ABS_Z
  pedal_inverted: true
  # Paddles: right ("+", upshift) is BTN_TOP2, left ("-", downshift) is BTN_PINKIE in the
  # hid-logitech button order. Left (green) = "clear", right (red) = "danger" (spec section 1).
  paddle_left_button: BTN_PINKIE
  paddle_right_button: BTN_TOP2
  # The resume button: after a torque-path fault the motor engages again only on a fresh press of
  # it (or the experimenter's resume). The round "PS" button in the middle of the wheel (choice:
  # away from the paddles, which answer the surveillance task, and hard to press by accident);
  # BTN_BASE6 in the hid-logitech order. Verify on the bench (docs/wheel_gateway.md).
  resume_button: BTN_BASE6
  # The G29 reports position only: rate is a filtered finite difference of the angle.
  rate_filter_tau_s: 0.02

can:
  # Shaft torque sensor frames (format in docs/wheel_gateway.md and can_sensor.py):
  #   byte 0-1 int16 little-endian torque (LSB torque_lsb_nm), byte 2 rolling counter (u8),
  #   byte 3 checksum = 0xff - ((id_lo + id_hi + b0 + b1 + b2) & 0xff), DLC 4.
  interface: socketcan
  channel: can0
  # Bus bitrate, set on the interface (`ip link set can0 up type can bitrate 500000`, as in
  # docs/wheel_gateway.md); python-can does not set it for socketcan. `masc doctor` compares the
  # interface's bitrate with this value.
  bitrate_bps: 500000
  arbitration_id: 0x2a0
  extended_id: false
  torque_lsb_nm: 0.001   # 1 mNm per LSB: +-32.767 Nm range
  sign: 1
  zero_offset_nm: 0.0    # tare, subtracted from the decoded torque
  # Lost frames tolerated between two accepted ones (counter jump <= max + 1); a repeated counter
  # (stuck sender) or a larger jump is rejected and the counter re-synchronised.
  max_counter_skip: 3
  # No accepted frame for this long -> the torque reading is invalid (envelope winds down).
  # 3 control periods, 15 frames at the sender's rate.
  stale_after_s: 0.03
  # Sender rate (project choice for the Raspberry Pi sender; the reference rate is not published).
  expected_rate_hz: 500.0
