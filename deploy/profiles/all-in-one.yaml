# Every process on this host; the router listens on loopback only. The processes are those of the
# process table (masc/lab/processes.py) whose roles a host of the profile takes.
name: all-in-one
description: router and every process as its own OS process on one machine
router:
  listen: ["tcp/127.0.0.1:7447"]
  host: local
hosts:
  local: {roles: [sim, eye, experimenter]}
restart: {policy: on-failure, max_restarts: 3}
