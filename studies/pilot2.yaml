# Pilot study 2 (spec section 5): 8 participants; autonomy (workload-adaptive / torque-adaptive
# max speed); 2 conditions; urgency 1.5 s only; BI estimator; NASA-TLX.
name: pilot2
title: "Pilot 2: workload- vs torque-adaptive max speed at high urgency"
source: spec section 5, pilot study 2 (training as Experiments 3-5)
participants: 8
base: {autonomy: nmpc, obstacles: true, bias_m: 0.0, consolidation: none, urgency: high, workload: estimator, max_time_s: 300}
factors:
  - name: autonomy
    scheme: true
    levels:
      - {id: adaptive, label: "workload-adaptive (Eq. 4.2)", set: {speed: adaptive}}
      - {id: torque_adaptive, label: "torque-adaptive (w = 50)", set: {speed: torque-adaptive}}
latin_square: {size: 2, balance: williams}
tracks: ["1", "2"]
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
session:
  expected_minutes: 36   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive adaptive", max_time_s: 120, set: {speed: adaptive, urgency: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined adaptive", kind: combined, max_time_s: 120, set: {speed: adaptive, urgency: none, pace_schedule: [low, high, high]}}
