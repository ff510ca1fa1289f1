# Lab rig: a Logitech G29 with the CAN shaft-torque sensor (docs/wheel_gateway.md for udev rules
# and `ip link set can0 up type can bitrate 500000`), everything else on this host.
name: lab-g29
description: G29 + CAN torque sensor on this host; a person drives; router on loopback
router:
  listen: ["tcp/127.0.0.1:7447"]
  host: local
hosts:
  local: {roles: [sim, eye, experimenter]}
restart: {policy: on-failure, max_restarts: 3}
processes:
  wheel_gateway: {args: ["--wheel-backend", "hardware"]}
  # the person steers the G29: the display's keys and gamepad must not add a torque
  display: {args: ["--no-steering"]}
