# Workload estimator (services/workload) and the simulated participant's eye model
# (services/participant/eyes.py, section `eyes`). Units in key names. Every value names its
# source; "assumed" marks a choice of this project where no published figure applies.
# Spec = ../shared/spec/testbed.md (reference testbed, section 1).

features:
  sample_rate_hz: 30.0               # Tobii Pro Glasses 2 at 30 Hz (spec section 1)
  window_s: 4.0                      # 4 s feature window (spec section 1)
  # I-VT fixation filter: 30 deg/s velocity threshold (Salvucci & Goldberg 2000; Olsen 2012,
  # "The Tobii I-VT fixation filter", default 30 deg/s).
  ivt_velocity_threshold_deg_s: 30.0
  min_fixation_s: 0.1                # Salvucci & Goldberg 2000: minimum fixation 100-200 ms
  max_gap_fill_s: 0.075              # Olsen 2012: gap fill-in, max gap 75 ms
  min_valid_pupil_fraction: 0.3      # assumed: pupil SVM needs >= 30% valid pupil samples
  min_fixations: 2                   # assumed: fixation SVM/GMM need >= 2 fixations per window
  min_valid_fraction: 0.3            # assumed: gaze HMM needs >= 30% valid samples

models:                              # spec Table 2.2: HMM (gaze), SVM (pupil, fixations), GMM
  hmm_states: 3                      # assumed: hidden states per class HMM
  hmm_iterations: 40                 # Baum-Welch iterations (assumed; converges in < 30 here)
  hmm_chunk_s: 20.0                  # training sequences cut into 20 s chunks (assumed)
  svm_c: 1.0                         # scikit-learn SVC default
  svm_gamma: scale                   # scikit-learn SVC default
  gmm_components: 4                  # assumed: mixture components per class GMM
  gmm_covariance: full
  calibration_folds: 3               # participant-grouped folds for calibration and fusion
  max_train_windows: 6000            # subsample above this many windows (training time)
  seed: 0

fusion:
  # Which evidence makes the estimate: "bi", the Bayesian-inference fusion of the four models
  # below (Experiments 4 and 5, pilot 2), or one model alone: hmm_gaze (Experiment 2's HMM on the
  # gaze trajectory), svm_pupil, svm_fixation, gmm_fixation_trajectory. A trial's
  # `workload_fusion` (schemas/trial.py, set by a study) takes precedence over this default.
  models: bi
  # Bayesian-inference fusion: fused log-odds = prior log-odds + sum_m weight_m * logit(p_m)
  # (naive Bayes with calibrated per-model likelihood ratios). "learned": weights fitted by
  # logistic regression on out-of-fold logits (corrects for correlated evidence); "equal": 1.
  weights: learned
  prior_high: 0.5                    # training uses balanced low/high blocks
  # Temporal prior: two-state forward filter, P(switch) per update = 1 - exp(-rate * period).
  # Urgency changes at most once per track half in Experiment 2 (minutes): one switch per ~30 s.
  switch_rate_per_s: 0.033
  # Consecutive 4 s windows at 10 Hz share 97.5% of their samples; counting each window's
  # evidence in full would count every sample 40 times. Weight 0.1 (assumed) = ~4 independent
  # looks per window length.
  evidence_weight: 0.1

output:
  smoothing_s: 1.0                   # 1 s moving average (spec section 1)
  # The published w "is the moving average of a binary classification" (spec section 1):
  # "decision": each update's class (moderate -> w_moderate, high -> w_high), then averaged;
  # "probability": w = w_moderate + (w_high - w_moderate) * P(high), then averaged.
  w_mapping: decision
  w_moderate: 50.0                   # spec: moderate workload w = 50
  w_high: 100.0                      # spec: over-loaded w = 100
  stale_after_s: 0.5                 # gaze input stale after 0.5 s -> state no-eye-data
  min_coverage: 0.5                  # window needs >= 50% of its samples to be "filled"
  # Pupil baseline: the protocol measures it twice (~30 s each) before training (spec section 5,
  # Experiment 2). Without a stored baseline the estimator measures one in the trial this long.
  baseline_in_trial_s: 30.0

training:
  window_step_s: 0.5                 # training windows every 0.5 s (assumed)
  model_file: var/workload/model.joblib   # relative to the repository root

