# Pilot study 1 (spec section 5): 8 participants; consolidation (workload-adaptive / torque-
# adaptive) x autonomy (unbiased / biased 0.8 m); 4 conditions; refresh rate 2.5 Hz only (high
# workload, w = 100); no surveys.
name: pilot1
title: "Pilot 1: workload- vs torque-adaptive consolidation x bias at 2.5 Hz"
source: spec section 5, pilot study 1 (training as Experiment 1)
participants: 8
base: {autonomy: nmpc, nmpc_cost: exp1, obstacles: true, urgency: none, speed: low, refresh_hz: 2.5, workload: "known:100", max_time_s: 300}
factors:
  - name: consolidation
    scheme: true
    levels:
      - {id: adaptive, label: workload-adaptive, set: {consolidation: adaptive}}
      - {id: torque_adaptive, label: torque-adaptive, set: {consolidation: torque-adaptive}}
  - name: bias
    levels:
      - {id: unbiased, set: {bias_m: 0.0}}
      - {id: biased, label: "biased 0.8 m", set: {bias_m: 0.8}}
latin_square: {size: 4, balance: williams}
tracks: ["1", "2", "3", "4"]
bias_sides: [left, right]
surveys: []
restart: {on_obstacle_hit: true, max_restarts: 3}
session:
  expected_minutes: 40   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "20hz none unbiased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 20.0, workload: "known:50", consolidation: none, bias_m: 0.0}}
  - {label: "2.5hz none unbiased", max_time_s: 240, track_length_m: 1800, set: {consolidation: none, bias_m: 0.0}}
  - {label: "2.5hz adaptive biased", max_time_s: 240, track_length_m: 1800, set: {consolidation: adaptive, bias_m: 0.8}}
  - {label: "2.5hz adaptive unbiased", max_time_s: 240, track_length_m: 1800, set: {consolidation: adaptive, bias_m: 0.0}}
  - {label: "2.5hz none biased", max_time_s: 240, track_length_m: 1800, set: {consolidation: none, bias_m: 0.8}}
notes: >-
  As Experiment 1: the NMPC minimises Eq. 3.3 (nmpc_cost exp1), biased trials alternate sides by
  position (bias_sides), training trials of ~2.5 min on 1800 m tracks.
