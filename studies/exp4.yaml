# Experiment 4 (spec section 5): 18 participants; autonomy (low / high / adaptive max speed,
# Eq. 4.2/4.3) x urgency; 6 conditions, 6x6 Latin square; fixed distance ~1200 m; BI estimator.
name: exp4
title: "Experiment 4: autonomy speed (low / high / adaptive) x urgency"
source: spec section 5, Experiment 4
participants: 18
base: {autonomy: nmpc, obstacles: true, bias_m: 0.0, consolidation: none, workload: estimator, max_time_s: 300}
factors:
  - name: autonomy
    scheme: true
    levels:
      - {id: low, label: "12.5 m/s", set: {speed: low}}
      - {id: high, label: "22.5 m/s", set: {speed: high}}
      - {id: adaptive, label: "adaptive (Eq. 4.2)", set: {speed: adaptive}}
  - name: urgency
    levels:
      - {id: high, label: "1.5 s", set: {urgency: high}}
      - {id: low, label: "6.5 s", set: {urgency: low}}
latin_square: {size: 6, balance: williams}
tracks: ["1", "2", "3", "4", "5", "6"]
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
session:
  expected_minutes: 66   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 270, set: {speed: low, urgency: none}}
  - {label: "drive high", max_time_s: 150, set: {speed: high, urgency: none}}
  - {label: "drive adaptive", max_time_s: 120, set: {speed: adaptive, urgency: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 180, set: {speed: low, pace_schedule: [low, high, high]}}
  - {label: "combined high", kind: combined, max_time_s: 120, set: {speed: high, pace_schedule: [low, high, high]}}
  - {label: "combined adaptive", kind: combined, max_time_s: 120, set: {speed: adaptive, pace_schedule: [low, high, high]}}
