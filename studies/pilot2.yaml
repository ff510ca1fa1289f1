# Pilot study 2 (spec section 5): 8 participants; autonomy (workload-adaptive / torque-adaptive
# max speed); 2 conditions; urgency 1.5 s only; BI estimator; NASA-TLX.
name: pilot2
title: "Pilot 2: workload- vs torque-adaptive max speed at high urgency"
source: spec section 5, pilot study 2 (training as Experiments 3-5)
participants: 8
base: {autonomy: nmpc, nmpc_cost: exp3-5, obstacles: true, bias_m: 0.0, consolidation: none, urgency: high, workload: estimator, max_time_s: 300}
factors:
  - name: autonomy
    scheme: true
    levels:
      - {id: adaptive, label: "workload-adaptive (Eq. 4.2)", set: {speed: adaptive}}
      - {id: torque_adaptive, label: "torque-adaptive (w = 50)", set: {speed: torque-adaptive}}
latin_square: {size: 2, balance: williams}
tracks: ["1", "2"]
track_length_m: 1500
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 3}
session:
  expected_minutes: 54   # a session with a person (masc.lab.studies.Study.estimated_minutes)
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
