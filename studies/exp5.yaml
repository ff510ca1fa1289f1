# Experiment 5 (spec section 5): 24 participants; consolidation (non-adaptive / adaptive Eq. 3.2) x
# autonomy (low / high / adaptive) x urgency; 12 conditions, 12x12 Latin square; 12 tracks of
# ~1200 m; BI estimator online; NASA-TLX.
name: exp5
title: "Experiment 5: consolidation x autonomy speed x urgency"
source: spec section 5, Experiment 5
participants: 24
base: {autonomy: nmpc, obstacles: true, bias_m: 0.0, workload: estimator, max_time_s: 300}
factors:
  - name: consolidation
    scheme: true
    levels:
      - {id: none, label: non-adaptive, set: {consolidation: none}}
      - {id: adaptive, label: "adaptive (Eq. 3.2)", set: {consolidation: adaptive}}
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
latin_square: {size: 12, balance: williams}
# Twelve different fixed-length (1200 m) tracks from the seeded generator.
tracks: ["gen:101", "gen:102", "gen:103", "gen:104", "gen:105", "gen:106",
         "gen:107", "gen:108", "gen:109", "gen:110", "gen:111", "gen:112"]
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
# As Experiments 3-4; the last training trial uses the adaptive consolidation.
session:
  expected_minutes: 89   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 270, set: {speed: low, urgency: none, consolidation: none}}
  - {label: "drive high", max_time_s: 150, set: {speed: high, urgency: none, consolidation: none}}
  - {label: "drive adaptive", max_time_s: 120, set: {speed: adaptive, urgency: none, consolidation: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 180, set: {speed: low, pace_schedule: [low, high, high], consolidation: none}}
  - {label: "combined high", kind: combined, max_time_s: 120, set: {speed: high, pace_schedule: [low, high, high], consolidation: none}}
  - {label: "combined adaptive, adaptive consolidation", kind: combined, max_time_s: 120, set: {speed: adaptive, pace_schedule: [low, high, high], consolidation: adaptive}}
