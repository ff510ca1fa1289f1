# Basic simulated drivers (services/driver). The full simulated participant is services/participant.
preview:
  lookahead_time_s: 1.0          # preview point distance = max(min, time * speed); two-point
  lookahead_min_m: 8.0           # visual control uses a far point about 1 s ahead (Salvucci & Gray 2004)
  wheelbase_m: 3.302
  arm_stiffness_nm_per_rad: 4.0  # hand-wheel angle error -> torque (neuromuscular admittance
  arm_damping_nm_s_per_rad: 0.25 # of a relaxed grip, order of Pick & Cole 2008 arm stiffness)
  torque_max_nm: 4.0             # strength bound of a seated driver on a small wheel
  obstacle_preview_m: 80.0       # obstacles seen this far ahead start an avoidance plan
  avoid_offset_m: 4.5            # lateral clearance target: obstacle radius + half width + margin
  avoid_ramp_in_m: 50.0          # station distance over which the offset builds up before it
  avoid_hold_after_m: 8.0        # offset held after passing the obstacle
  avoid_ramp_out_m: 35.0         # distance to return to the centre line
