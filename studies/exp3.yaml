# Experiment 3 (spec section 5): 12 participants; autonomy max speed (12.5 / 22.5 m/s) x urgency
# (1.5 / 6.5 s); 4 conditions, 4x4 Latin square; no bias; obstacles; NASA-TLX.
name: exp3
title: "Experiment 3: autonomy max speed x urgency"
source: spec section 5, Experiment 3
participants: 12
base: {autonomy: nmpc, obstacles: true, bias_m: 0.0, consolidation: none, workload: "known:50", max_time_s: 300}
factors:
  - name: speed
    scheme: true
    levels:
      - {id: low, label: "12.5 m/s", set: {speed: low}}
      - {id: high, label: "22.5 m/s", set: {speed: high}}
  - name: urgency
    levels:
      - {id: high, label: "1.5 s", set: {urgency: high}}
      - {id: low, label: "6.5 s", set: {urgency: low}}
latin_square: {size: 4, balance: williams}
tracks: ["1", "2", "3", "4"]
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
# Driving-only with each autonomy (low ~4-5 min, high ~2-3 min); one surveillance-only trial
# (low ~1 min, then high ~2 min); then combined trials (first minute low urgency, rest high).
session:
  expected_minutes: 47   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 270, set: {speed: low, urgency: none}}
  - {label: "drive high", max_time_s: 150, set: {speed: high, urgency: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 180, set: {speed: low, pace_schedule: [low, high, high]}}
  - {label: "combined high", kind: combined, max_time_s: 120, set: {speed: high, pace_schedule: [low, high, high]}}
notes: >-
  Workload is not used by any condition (non-adaptive consolidation and speed): known:50.
  "First minute low urgency, rest high" is approximated by the pace schedule low, high, high
  (thirds of the track).
