# Experiment 2 (spec section 5): 12 participants; consolidation (non-adaptive / modified adaptive
# Eq. 3.4) x surveillance urgency order; 4 conditions, 4x4 Latin square. Each track is split in
# halves with different pace (1.5 s then 6.5 s, or 6.5 s then 1.5 s); bias ~1 m; no obstacles;
# constant 15 m/s; HMM estimator online. Workload and trust per half of the track; Jian trust.
name: exp2
title: "Experiment 2: consolidation x urgency order (modified adaptive, eyes-on-road)"
source: spec section 5, Experiment 2
participants: 12
base: {autonomy: nmpc, obstacles: false, bias_m: 1.0, speed: constant, workload: estimator, max_time_s: 300}
factors:
  - name: consolidation
    scheme: true
    levels:
      - {id: none, label: non-adaptive, set: {consolidation: none}}
      - {id: modified, label: "modified adaptive (Eq. 3.4)", set: {consolidation: modified}}
  - name: urgency
    levels:
      - {id: high_low, label: "1.5 s then 6.5 s", set: {pace_schedule: [high, low]}}
      - {id: low_high, label: "6.5 s then 1.5 s", set: {pace_schedule: [low, high]}}
latin_square: {size: 4, balance: williams}
tracks: ["1", "2", "3", "4"]
surveys: [workload_scale, trust_scale, jian_trust]
restart: {on_obstacle_hit: true, max_restarts: 3}
# Two driving-only trials (~1.5 min each), three surveillance-only trials (~60 s), four combined.
session:
  expected_minutes: 59   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive none", max_time_s: 90, set: {consolidation: none, urgency: none}}
  - {label: "drive modified", max_time_s: 90, set: {consolidation: modified, urgency: none}}
  - {label: "surveillance low", kind: surveillance-only, max_time_s: 60, set: {urgency: low}}
  - {label: "surveillance high", kind: surveillance-only, max_time_s: 60, set: {urgency: high}}
  - {label: "surveillance mixed", kind: surveillance-only, max_time_s: 60, set: {pace_schedule: [low, high]}}
  - {label: "combined none high-low", kind: combined, max_time_s: 120, set: {consolidation: none, pace_schedule: [high, low]}}
  - {label: "combined modified low-high", kind: combined, max_time_s: 120, set: {consolidation: modified, pace_schedule: [low, high]}}
  - {label: "combined none low-high", kind: combined, max_time_s: 120, set: {consolidation: none, pace_schedule: [low, high]}}
  - {label: "combined modified high-low", kind: combined, max_time_s: 120, set: {consolidation: modified, pace_schedule: [high, low]}}
notes: >-
  Surveys per half of the track are asked once per trial here (the simulated participant answers
  for the whole trial). The pupil baseline (measured twice before training) is the estimator's.
