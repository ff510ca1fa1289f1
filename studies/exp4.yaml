# Experiment 4 (spec section 5): 18 participants; autonomy (low / high / adaptive max speed,
# Eq. 4.2/4.3) x urgency; 6 conditions, 6x6 Latin square; fixed distance ~1200 m; BI estimator.
name: exp4
title: "Experiment 4: autonomy speed (low / high / adaptive) x urgency"
source: spec section 5, Experiment 4
participants: 18
base: {autonomy: nmpc, nmpc_cost: exp3-5, obstacles: true, bias_m: 0.0, consolidation: none, workload: estimator, max_time_s: 300}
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
track_length_m: 1500
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
session:
  expected_minutes: 70   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 400, track_length_m: 3400, set: {speed: low, urgency: none}}
  - {label: "drive high", max_time_s: 250, track_length_m: 3400, set: {speed: high, urgency: none}}
  - {label: "drive adaptive", max_time_s: 250, track_length_m: 2200, set: {speed: adaptive, urgency: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 300, track_length_m: 2250, set: {speed: low, urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined high", kind: combined, max_time_s: 200, track_length_m: 2700, set: {speed: high, urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined adaptive", kind: combined, max_time_s: 250, track_length_m: 2000, set: {speed: adaptive, urgency: none, pace_schedule: [low, high, high]}}
notes: >-
  The NMPC minimises Eq. 4.1 (nmpc_cost exp3-5).
  Tracks of 1500 m (track_length_m): the reference trials at 12.5 m/s lasted about 122 s from
  standstill to the end of the track; the text says "around 1200 m" but the timing fits 1.5 km.
  Training by track length (max_time_s only a safety cap): driving-only low ~4.5 min (3400 m at
  12.5 m/s), high ~2.5 min (3400 m at 22.5 m/s), adaptive ~2 min (2200 m); the surveillance-only
  trial low for a minute then high for two (pace schedule low, high, high over 180 s); combined
  trials of ~3 min at low speed (2250 m), ~2 min at high (2700 m) and adaptive (2000 m), their
  first third at low urgency ("first minute low urgency, rest high"; the spec gives no length).
