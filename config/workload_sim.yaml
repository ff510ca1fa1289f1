# Labelled sessions generated from the simulated participant's eye model, for training and
# evaluating the workload estimator in silico (`masc workload train|evaluate --simulated`).
# A glance schedule per surveillance set stands in for the participant's attention model.
baseline_recordings: 2             # protocol: pupil baseline measured twice (spec section 5)
baseline_recording_s: 30.0         # ~30 s each (spec section 5)
block_s: 60.0                      # assumed: alternating urgency blocks of 60 s
blocks: [low, high, low, high]
dwell_scale_log_sd: 0.2            # assumed: per-participant scale of dwell times
load_sd: 0.05                      # assumed: per-participant offset of experienced load
low:
  pace_s: 6.5                      # low urgency: a new image set every 6.5 s (spec section 1)
  load: 0.3                        # assumed task demand (0..1)
  react_median_s: 0.5              # assumed: alert-to-glance latency
  dwell_median_s: 1.8              # assumed: glance duration on the surveillance screen
  dwell_log_sd: 0.35
  look_prob: 0.95                  # assumed: probability of glancing at a set
  extra_check_prob: 0.25           # assumed: second glance at the same set
  elsewhere_prob: 0.05             # assumed: glance at wheel/paddles per set
  elsewhere_dwell_s: 0.3
high:
  pace_s: 1.5                      # high urgency: a new image set every 1.5 s (spec section 1)
  load: 0.8
  react_median_s: 0.35
  dwell_median_s: 0.8
  dwell_log_sd: 0.3
  look_prob: 0.8
  extra_check_prob: 0.0
  elsewhere_prob: 0.05
  elsewhere_dwell_s: 0.3
train_fraction: 0.5                # share of simulated participants used for training

