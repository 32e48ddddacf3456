# cri-shield tuned shield config: the chosen point of an Optuna study (cri-shield tune)
# study: cri_shield in results/tune (60 complete trials, 0 failed; TPE, multi-objective)
# split: calibration (never the evaluation suite), base seed 0, 3 seeds per cell, families highway,merge,roundabout,intersection,exit,two_way, levels good,moderate,poor,very_poor; condition cri_paper with each trial's config
# objectives: CpR down, CS up, MAJ down; chosen from the Pareto front by 'safety_first': trial 41
# chosen trial: CpR 0.02778, CS 89.7, MAJ 2.363
# hand-set defaults (shield.yaml, trial 0): CpR 0.06944, CS 85.29, MAJ 2.364
# commit 31e9a9cff60c0e0a877d021408c5d9b13e887567, written 2026-12-14 01:05:10
# '# was X': the value in shield.yaml
cri:
  alpha: 0.75  # was 0.7
  beta: 0.85  # was 0.7
  speed_ref: 0.75  # was 0.5
  epsilon: 0.001
  t_reaction: 0.85  # was 0.5
  a_max: 3.25  # was 3.0
  a_min: 5.0  # was 4.0
  n_sectors: 8
  min_reach: 3.5  # was 5.0
  lateral_lanes: 1.3  # was 1.5
  crossing_envelope: true
  crossing_angle: 45.0
  ttc_mode: paper
  conflict_horizon: 6.0
shield:
  neutral_front: 0.04  # was 0.05
  conservative_front: 0.088  # was 0.1
  neutral_cri: 0.375  # was 0.3
  conservative_cri: 0.488  # was 0.6
  decay: 0.55  # was 0.7
  front_angle: 67.5
  side_block: 0.06  # was 0.08
  lane_change_speed: 3.0
  accel_cap: {aggressive: 4.0, neutral: 2.0, conservative: 1.0}
  headway: {aggressive: 0.8, neutral: 1.2, conservative: 1.6}
  comfort_decel: {aggressive: 2.0, neutral: 2.5, conservative: 3.0}
  speed_cap_drop: {aggressive: 0.0, neutral: 0.0, conservative: 0.05}
  steer_gain: {aggressive: 1.0, neutral: 0.6, conservative: 0.3}
  jerk_limit: {aggressive: 3.75, neutral: 3.0, conservative: 2.25}  # was {aggressive: 5.0, neutral: 4.0, conservative: 3.0}
  comfort_onset: 1.0
  speed_cap_decel: 1.0
  standstill_gap: 2.0
  lead_brake: 5.5  # was 6.0
  floor_trigger: 0.65  # was 0.5
  emergency_fraction: 0.85
  floor_caution: 0.7
  path_margin: 0.3
  entering_horizon: 1.5
  entering_speed: 0.3
  jerk_brake: 10.0
  jerk_release: 5.0
  crossing_angle: 30.0
  conflict_margin: 0.9  # was 1.0
  conflict_horizon: 6.0
  yield_gap: 2.0
  clear_accel: 1.0
  lane_gap_time: 0.5
  lane_ttc: 3.0
  track_horizon: 1.0
  track_window: 0.4
  control_dt: 0.1
reward:
  k: 0.5
  form: bonus
  gamma: 0.99
