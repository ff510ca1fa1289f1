# A short session for `make demo`: the simulated participant in real time on the all-in-one
# deployment, through the experimenter service like a person (consent, demographics, the wheel
# set-up, the sickness questionnaire, two trials with surveys). Not a published design: Experiment
# 5's adaptive conditions (modified consolidation Eq. 3.4 vs none, adaptive speed Eq. 4.2/4.3, the
# live estimate, high urgency) on two short generated tracks.
name: demo
title: "Demo: two short trials, non-adaptive vs modified adaptive consolidation"
source: MASC demo (not a published design)
participants: 1
base: {autonomy: nmpc, workload: estimator, obstacles: true, speed: adaptive, urgency: high,
       max_time_s: 120}
factors:
  - name: consolidation
    scheme: true
    levels:
      - {id: none, label: non-adaptive, set: {consolidation: none}}
      - {id: modified, label: "modified adaptive (Eq. 3.4)", set: {consolidation: modified}}
latin_square: {size: 2, balance: williams}
# 600 m each (about 50 s at the adaptive speed); obstacles from 250 m on
tracks: ["gen:7:600", "gen:8:600"]
surveys: [nasa_tlx, trust_scale]
restart: {on_obstacle_hit: true, max_restarts: 1}
training: []
session:
  # the simulated eye tracker needs no calibration; the estimator measures the pupil baseline
  # in the trial (config/workload.yaml output.baseline_in_trial_s)
  eye_setup: "no"
  expected_minutes: 21   # a session with a person (masc.lab.studies.Study.estimated_minutes)
notes: >-
  With the simulated participant `make demo` takes about 2.5 minutes in real time: every module its own process, the recorder writing each
  attempt, the experimenter service persisting the session.
