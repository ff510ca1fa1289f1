# Experiment 2 (spec section 5): 12 participants; consolidation (non-adaptive / modified adaptive
# Eq. 3.4) x surveillance urgency order; 4 conditions, 4x4 Latin square. Each track is split in
# halves with different pace (1.5 s then 6.5 s, or 6.5 s then 1.5 s); bias ~1 m; no obstacles;
# constant 15 m/s; HMM estimator online. Workload and trust per half of the track; Jian trust.
name: exp2
title: "Experiment 2: consolidation x urgency order (modified adaptive, eyes-on-road)"
source: spec section 5, Experiment 2
participants: 12
base: {autonomy: nmpc, nmpc_cost: exp2, obstacles: false, bias_m: 1.0, speed: constant, workload: estimator, workload_fusion: hmm_gaze, max_time_s: 300}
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
surveys: [jian_trust]
surveys_per_half: [workload_scale, trust_scale]
restart: {on_obstacle_hit: true, max_restarts: 3}
# Two driving-only trials (~1.5 min each), three surveillance-only trials (~60 s), four combined.
session:
  expected_minutes: 64   # a session with a person (masc.lab.studies.Study.estimated_minutes)
training:
  - {label: "drive none", max_time_s: 150, track_length_m: 1350, set: {consolidation: none, urgency: none}}
  - {label: "drive modified", max_time_s: 150, track_length_m: 1350, set: {consolidation: modified, urgency: none}}
  - {label: "surveillance low", kind: surveillance-only, max_time_s: 60, set: {urgency: low}}
  - {label: "surveillance high", kind: surveillance-only, max_time_s: 60, set: {urgency: high}}
  - {label: "surveillance mixed", kind: surveillance-only, max_time_s: 60, set: {pace_schedule: [low, high]}}
  - {label: "combined none high-low", kind: combined, max_time_s: 180, track_length_m: 1800, set: {consolidation: none, pace_schedule: [high, low]}}
  - {label: "combined modified low-high", kind: combined, max_time_s: 180, track_length_m: 1800, set: {consolidation: modified, pace_schedule: [low, high]}}
  - {label: "combined none low-high", kind: combined, max_time_s: 180, track_length_m: 1800, set: {consolidation: none, pace_schedule: [low, high]}}
  - {label: "combined modified high-low", kind: combined, max_time_s: 180, track_length_m: 1800, set: {consolidation: modified, pace_schedule: [high, low]}}
notes: >-
  The NMPC minimises Eq. 3.5 (nmpc_cost exp2) at the constant 15 m/s. The estimator is the HMM on
  the gaze trajectory alone (workload_fusion hmm_gaze; spec section 5: "HMM estimator online").
  Urgency is a factor whose two levels live in the two halves of each track (pace_schedule): the
  metrics are computed per half as well (trials.csv `<metric>_urgency_high` / `_urgency_low`),
  and the workload and trust scales are asked once per half (surveys_per_half), the simulated
  participant answering each half from what it experienced in it; the Jian checklist once per
  trial. Track length: the spec gives none for Experiment 2; the reference tracks' 1200 m (80 s,
  40 s a half, at 15 m/s). Training: driving-only trials of ~1.5 min (1350 m at 15 m/s), combined
  trials of 2 min (1800 m; their length is not given). The pupil baseline (measured twice before
  training) is the estimator's.
