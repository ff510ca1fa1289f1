# Experiment 1 (spec section 5): 8 participants; consolidation (non-adaptive / adaptive Eq. 3.2)
# x autonomy (unbiased / biased 0.8 m) x screen refresh rate (20 / 2.5 Hz); 8 conditions, 8x8
# Latin square; obstacles on the centre line. Workload taken as known: 20 Hz moderate (w = 50),
# 2.5 Hz high (w = 100). Uni-dimensional workload and trust scales after each trial.
name: exp1
title: "Experiment 1: consolidation x bias x refresh rate (known workload)"
source: spec section 5, Experiment 1; training phases as listed there
participants: 8
base: {autonomy: nmpc, nmpc_cost: exp1, obstacles: true, urgency: none, speed: low, max_time_s: 300}
factors:
  - name: consolidation
    scheme: true
    levels:
      - {id: none, label: non-adaptive, set: {consolidation: none}}
      - {id: adaptive, label: "adaptive (Eq. 3.2)", set: {consolidation: adaptive}}
  - name: bias
    levels:
      - {id: unbiased, set: {bias_m: 0.0}}
      - {id: biased, label: "biased 0.8 m", set: {bias_m: 0.8}}
  - name: refresh
    levels:
      - {id: 20hz, label: "20 Hz (w = 50)", set: {refresh_hz: 20.0, workload: "known:50"}}
      - {id: 2.5hz, label: "2.5 Hz (w = 100)", set: {refresh_hz: 2.5, workload: "known:100"}}
latin_square: {size: 8, balance: williams}
# Eight different tracks, one per position: the six reference tracks and two more generated ones
# of the same difficulty band (turn per km 1.88-1.94 rad, minimum radius 150-160 m).
tracks: ["1", "2", "3", "4", "5", "6", "gen:239", "gen:309"]
track_assignment: position
# Biased to the left at even positions, to the right at odd ones (spec: "left or right").
bias_sides: [left, right]
surveys: [workload_scale, trust_scale]
restart: {on_obstacle_hit: true, max_restarts: 3}
# Five driving-only trials of ~2.5 min: 20 Hz non-adaptive unbiased; then at 2.5 Hz:
# non-adaptive unbiased, adaptive biased, adaptive unbiased, non-adaptive biased.
session:
  expected_minutes: 58   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "20hz none unbiased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 20.0, workload: "known:50", consolidation: none, bias_m: 0.0}}
  - {label: "2.5hz none unbiased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 2.5, workload: "known:100", consolidation: none, bias_m: 0.0}}
  - {label: "2.5hz adaptive biased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 2.5, workload: "known:100", consolidation: adaptive, bias_m: 0.8}}
  - {label: "2.5hz adaptive unbiased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 2.5, workload: "known:100", consolidation: adaptive, bias_m: 0.0}}
  - {label: "2.5hz none biased", max_time_s: 240, track_length_m: 1800, set: {refresh_hz: 2.5, workload: "known:100", consolidation: none, bias_m: 0.8}}
notes: >-
  The NMPC minimises Eq. 3.3 (nmpc_cost exp1). The spec says biased "left or right": the biased
  trials alternate sides by position (bias_sides), so each biased condition is driven to the left
  by half the participants and to the right by the other half. Speed: the NMPC of Experiment 1
  chooses its own speed (time term of Eq. 3.3); "low" caps it at 12.5 m/s here. Training trials of
  ~2.5 min: 1800 m tracks (about 2.4 min at 12.5 m/s from standstill; the 240 s cap is only a
  safety bound). The counterbalanced trials keep the reference tracks' 1200 m (the spec gives no
  length for Experiment 1).
