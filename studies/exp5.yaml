# Experiment 5 (spec section 5): 24 participants; consolidation (non-adaptive / adaptive Eq. 3.2) x
# autonomy (low / high / adaptive) x urgency; 12 conditions, 12x12 Latin square; 12 tracks of
# ~1200 m; BI estimator online; NASA-TLX.
name: exp5
title: "Experiment 5: consolidation x autonomy speed x urgency"
source: spec section 5, Experiment 5
participants: 24
base: {autonomy: nmpc, nmpc_cost: exp3-5, obstacles: true, bias_m: 0.0, workload: estimator, max_time_s: 300}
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
# Twelve different fixed-length tracks from the seeded generator (1500 m: track_length_m).
tracks: ["gen:101", "gen:102", "gen:103", "gen:104", "gen:105", "gen:106",
         "gen:107", "gen:108", "gen:109", "gen:110", "gen:111", "gen:112"]
track_length_m: 1500
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
# As Experiments 3-4; the last training trial uses the adaptive consolidation.
session:
  expected_minutes: 95   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 400, track_length_m: 3400, set: {speed: low, urgency: none, consolidation: none}}
  - {label: "drive high", max_time_s: 250, track_length_m: 3400, set: {speed: high, urgency: none, consolidation: none}}
  - {label: "drive adaptive", max_time_s: 250, track_length_m: 2200, set: {speed: adaptive, urgency: none, consolidation: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 300, track_length_m: 2250, set: {speed: low, urgency: none, pace_schedule: [low, high, high], consolidation: none}}
  - {label: "combined high", kind: combined, max_time_s: 200, track_length_m: 2700, set: {speed: high, urgency: none, pace_schedule: [low, high, high], consolidation: none}}
  - {label: "combined adaptive, adaptive consolidation", kind: combined, max_time_s: 250, track_length_m: 2000, set: {speed: adaptive, urgency: none, pace_schedule: [low, high, high], consolidation: adaptive}}
notes: >-
  The NMPC minimises Eq. 4.1 (nmpc_cost exp3-5).
  Tracks of 1500 m (track_length_m): the reference trials at 12.5 m/s lasted about 122 s from
  standstill to the end of the track; the text says "around 1200 m" but the timing fits 1.5 km.
  Training by track length (max_time_s only a safety cap): driving-only low ~4.5 min (3400 m at
  12.5 m/s), high ~2.5 min (3400 m at 22.5 m/s), adaptive ~2 min (2200 m); the surveillance-only
  trial low for a minute then high for two (pace schedule low, high, high over 180 s); combined
  trials of ~3 min at low speed (2250 m), ~2 min at high (2700 m) and adaptive (2000 m), their
  first third at low urgency ("first minute low urgency, rest high"; the spec gives no length).
