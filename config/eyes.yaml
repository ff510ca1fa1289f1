# The simulated participant's eyes: population of individual differences and eye-movement and
# pupil dynamics (services/participant/eyes.py).
# Individual differences (drawn per participant, seeded).
# Light-adapted pupil of young adults about 4-5 mm at screen luminances, inter-individual SD
# about 0.8 mm (Winn et al. 1994, IOVS 35:1132; Watson & Yellott 2012, J Vis 12(10):12).
baseline_pupil_mm: {mean: 4.2, sd: 0.8, min: 2.5, max: 7.5}
# Task-evoked pupillary response: a few tenths of a mm, up to ~0.5 mm at high demand
# (Kahneman & Beatty 1966, Science 154:1583; Beatty 1982, Psychol Bull 91:276).
tepr_gain_mm: {mean: 0.45, sd: 0.15, min: 0.05, max: 1.0}
# Left/right difference: physiological anisocoria >= 0.4 mm in ~20% of people
# (Lam, Thompson & Corbett 1987, Am J Ophthalmol 104:69) -> SD ~0.3 mm.
anisocoria_mm: {mean: 0.0, sd: 0.3, min: -1.0, max: 1.0}
fixation_scale_log_sd: 0.15        # assumed: individual scale of fixation durations
blink_rate_scale_log_sd: 0.4       # large individual spread (Bentivoglio et al. 1997)
# Tobii Pro Glasses 2: accuracy ~0.6 deg (Tobii accuracy and precision test report);
# per-participant calibration offset per axis.
calibration_offset_deg_sd: 0.5
# Fixations in scene viewing: mean ~330 ms, right-skewed (Rayner 2009, Q J Exp Psychol 62:1457).
fixation_median_s: 0.28
fixation_log_sd: 0.45
fixation_min_s: 0.08
# Load effect on fixation duration: reports differ in sign (Recarte & Nunes 2000 find longer
# fixations with mental imagery tasks; time-pressured search shortens them). Assumed: -0.2
# (shorter fixations at a fast pace). Configurable.
fixation_load_gain: -0.2
# Saccade amplitudes in scene viewing: right-skewed, mean ~4 deg (Rayner 2009).
saccade_amplitude_mean_deg: 4.0
saccade_amplitude_shape: 2.0
# Main sequence: D = 21 ms + 2.2 ms/deg * A (Carpenter 1988, Movements of the Eyes).
saccade_duration_intercept_s: 0.021
saccade_duration_slope_s_per_deg: 0.0022
# Where fixations fall: on the road around the far point above the screen centre; the whole
# image set on the surveillance screen (assumed).
driving_gaze: {focus_x_frac: 0.5, focus_y_frac: 0.42, spread_x_frac: 0.12, spread_y_frac: 0.08}
surveillance_gaze: {focus_x_frac: 0.5, focus_y_frac: 0.5, spread_x_frac: 0.22, spread_y_frac: 0.22}
elsewhere_point_px: [960.0, 1300.0]  # below the driving screen: wheel and paddles (assumed)
elsewhere_spread_px: 60.0
# Gaze concentration on the road under load: spread shrinks by 30% at load 1 (Recarte & Nunes
# 2000, J Exp Psychol Appl 6:31; Victor, Harbluk & Engstrom 2005, Transp Res F 8:167).
load_gaze_concentration: 0.3
# Fixational eye movements (Martinez-Conde, Macknik & Hubel 2004, Nat Rev Neurosci 5:229):
# drift of a few arcmin, microsaccades 1-2 per second, amplitude up to ~1 deg (typ. 0.25-0.5).
drift_sd_deg: 0.08
drift_tau_s: 0.5                   # assumed
microsaccade_rate_hz: 1.5
microsaccade_amplitude_deg: 0.3
# Pupil dynamics: impulse response peaking at ~930 ms (Hoeks & Levelt 1993, Behav Res Methods
# 25:16) -> first-order time constant 0.93 s; slow unrest of ~0.1 mm (assumed, order of
# resting pupil fluctuations); tracker pupil noise 0.03 mm (assumed).
tepr_tau_s: 0.93
unrest_sd_mm: 0.1
unrest_tau_s: 2.0
pupil_noise_mm: 0.03
# Blinks: ~17/min at rest, fewer in visually demanding tasks (Bentivoglio et al. 1997, Mov
# Disord 12:1028) -> 12/min; mental load raises the rate (Recarte et al. 2008, Span J Psychol
# 11:374) -> +30% at load 1; duration ~100-400 ms, median 0.2 s (Caffier et al. 2003, Eur J Appl
# Physiol 89:319).
blink_rate_per_min: 12.0
blink_rate_load_gain: 0.3
blink_duration_median_s: 0.2
blink_duration_log_sd: 0.3
dropout_prob: 0.02                 # assumed: random tracker data loss per sample
precision_deg_sd: 0.25             # assumed sample noise of a head-mounted tracker
