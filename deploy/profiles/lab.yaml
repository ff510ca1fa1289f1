# A lab of three machines on one network: the simulation host (the wheel, the vehicle, the
# displays, the recorder and the one lab router), the eye-tracker host (the tracker and the
# workload estimate) and the experimenter's machine (the experimenter service, Foxglove). Each
# runs `masc up --profile lab --host ROLE`; the router listens on every interface of the sim host
# and the others connect to it (`--connect tcp/ADDRESS:7447` where the name below does not
# resolve). deploy/systemd has a unit per role.
name: lab
description: sim, eye-tracker and experimenter hosts; one router on the sim host
router:
  listen: ["tcp/0.0.0.0:7447"]
  host: sim
  connect: ["tcp/masc-sim.lab:7447"]
hosts:
  sim: {roles: [sim]}
  eye: {roles: [eye]}
  experimenter: {roles: [experimenter]}
restart: {policy: on-failure, max_restarts: 3}
processes:
  wheel_gateway: {args: ["--wheel-backend", "hardware"]}
  display: {args: ["--no-steering"]}
