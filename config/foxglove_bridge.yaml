# Foxglove / Lichtblick bridge (services/foxglove_bridge): every logged topic of a live trial over
# the Foxglove WebSocket protocol, plus the track, obstacles and vehicle as 3D scene entities.
# Validated by services/foxglove_bridge/params.py:BridgeParams. Units in key names.
host: 127.0.0.1             # loopback by default: open ws://127.0.0.1:8766 on this machine
port: 8766                  # 8765 is Foxglove's usual port, taken here by the surveillance page
scene_period_s: 1.0         # the static scene (track, obstacles) is re-sent this often
vehicle_rate_hz: 25.0       # vehicle pose (/tf, /scene/vehicle) at most this often
line_step_m: 2.0            # centre line and road edges sampled every this many metres
vehicle_box_m: [4.6, 2.2, 1.9]   # length, width, height of the vehicle's box (HMMWV, approximate)
obstacle_height_m: 1.2
