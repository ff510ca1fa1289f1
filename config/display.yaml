# Driver display (services/display): the 3D driver view in a browser, its refresh model and the
# keyboard/gamepad steering. Validated by services/display/params.py:DisplayParams. Units in key
# names. What the page shows and why: docs/display.md.

server:
  host: 127.0.0.1           # loopback by default; the participant's browser runs on this machine
  port: 8770

# road: the Simulink 3D Animation look (grey road, dashed white centre line, green cylinders,
# trees); offroad: the Unreal Engine 4 look (sand road, green centre dots, red barrels that burst,
# grass and rocks). Spec section 1. A page may ask for the other one with ?theme=NAME.
theme: road

camera:
  # Horizontal field of view of the view on the main screen. Set it for the lab's screen: the
  # geometrically correct value is 2 atan(screen width / 2 / viewing distance), e.g. 42 deg for
  # a 24" 16:9 monitor (53.1 cm) at 70 cm. 60 deg is this project's default (the reference's
  # value is not published): a wider view, with the bonnet and its hook in sight.
  horizontal_fov_deg: 60.0
  eye_forward_m: 0.0        # driver's eye ahead of the vehicle's reference point (x_m, y_m)
  eye_left_m: 0.0           # 0: the view is centred on the vehicle's centre line, like the hook
  eye_height_m: 1.8         # above the road (HMMWV driver's eye, project estimate)
  tilt_down_deg: 1.0        # the view looks this far below the horizon
  near_m: 0.5              # nearer than the bonnet's back edge; larger keeps far depth precise
  far_m: 800.0

scene:
  centre_dash_m: 3.0        # road theme: white dashes of this length ...
  centre_gap_m: 6.0         # ... and gaps
  centre_line_width_m: 0.3
  dot_spacing_m: 4.0        # offroad theme: green dots on the centre line
  dot_radius_m: 0.3
  obstacle_height_m: 1.2    # obstacles' radius is the track's (world/track.py)
  sample_step_m: 2.0        # centre line sampled every this many metres for the road mesh
  cue_spacing_m: 9.0        # speed cues (trees; grass and rocks) along each roadside ...
  cue_min_offset_m: 12.5    # ... at least this far from the centre line (the road is 10 m each side)
  cue_max_offset_m: 60.0
  cue_seed: 7               # placement is the same on every run of a track
  fog_near_m: 180.0
  fog_far_m: 700.0

bonnet:                     # in the vehicle frame, from the eye point
  front_m: 2.9              # the bonnet's front edge ahead of the eye
  back_m: 1.0
  half_width_m: 1.1
  drop_m: 0.5               # bonnet top below the eye
  hook_height_m: 0.16       # the hook stands on the bonnet's front edge, at the vehicle centre

alert:
  hit_alert_s: 2.0          # the obstacle-hit alert stays this long (trial time)
  burst_s: 1.2              # offroad barrels burst over this time
  tone_hz: 520.0            # alert tone (Web Audio), also for the experimenter in the room
  tone_s: 0.6
  tone_gain: 0.4

steering:
  enabled: true             # only in trials a person drives (TrialConfig.driver "human")
  # Keys that do not clash with the surveillance task (Left/C clear, Right/D danger) nor with F
  # (full screen): J steers left, L right.
  left_keys: ["j"]
  right_keys: ["l"]
  key_torque_nm: 1.6        # torque while a key is held (tau_h_max of Eq. 3.2 is 1.7 Nm)
  ramp_nm_per_s: 12.0       # rise and fall of the key torque (a step would jolt the wheel)
  gamepad_axis: 0           # Gamepad API axis index (left stick x, or a wheel's steering axis)
  gamepad_torque_nm: 2.0    # torque at full deflection (left of centre is positive)
  gamepad_deadzone: 0.06
  # no page input for this long -> zero torque; with the 10 ms publishing period the torque is
  # zero within 100 ms of the last input
  input_stale_s: 0.08
  heartbeat_s: 0.025        # a page repeats its input state this often while it has any

status:
  period_s: 1.0             # display/status on the bus
  rate_window_s: 5.0        # the page's achieved-rate window
  latency_frames: 400       # latency percentiles over this many last frames

photodiode:
  patch_px: 120             # ?photodiode=1: a patch in the top-left corner, white on even frames
