# Experiment 3 (spec section 5): 12 participants; autonomy max speed (12.5 / 22.5 m/s) x urgency
# (1.5 / 6.5 s); 4 conditions, 4x4 Latin square; no bias; obstacles; NASA-TLX.
name: exp3
title: "Experiment 3: autonomy max speed x urgency"
source: spec section 5, Experiment 3
participants: 12
base: {autonomy: nmpc, nmpc_cost: exp3-5, obstacles: true, bias_m: 0.0, consolidation: none, workload: "known:50", max_time_s: 300}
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
track_length_m: 1500
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
# Driving-only with each autonomy (low ~4-5 min, high ~2-3 min); one surveillance-only trial
# (low ~1 min, then high ~2 min); then combined trials (first minute low urgency, rest high).
session:
  expected_minutes: 50   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive low", max_time_s: 400, track_length_m: 3400, set: {speed: low, urgency: none}}
  - {label: "drive high", max_time_s: 250, track_length_m: 3400, set: {speed: high, urgency: none}}
  - {label: "surveillance low then high", kind: surveillance-only, max_time_s: 180, set: {urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined low", kind: combined, max_time_s: 300, track_length_m: 2250, set: {speed: low, urgency: none, pace_schedule: [low, high, high]}}
  - {label: "combined high", kind: combined, max_time_s: 200, track_length_m: 2700, set: {speed: high, urgency: none, pace_schedule: [low, high, high]}}
notes: >-
  The NMPC minimises Eq. 4.1 (nmpc_cost exp3-5).
  Workload is not used by any condition (non-adaptive consolidation and speed): known:50.
  "First minute low urgency, rest high" is approximated by the pace schedule low, high, high
  (thirds of the track).
  Tracks of 1500 m (track_length_m): the reference trials at 12.5 m/s lasted about 122 s from
  standstill to the end of the track; the text says "around 1200 m" but the timing fits 1.5 km.
  Training by track length (max_time_s only a safety cap): driving-only low ~4.5 min (3400 m at
  12.5 m/s), high ~2.5 min (3400 m at 22.5 m/s), adaptive ~2 min (2200 m); the surveillance-only
  trial low for a minute then high for two (pace schedule low, high, high over 180 s); combined
  trials of ~3 min at low speed (2250 m), ~2 min at high (2700 m) and adaptive (2000 m), their
  first third at low urgency ("first minute low urgency, rest high"; the spec gives no length).
