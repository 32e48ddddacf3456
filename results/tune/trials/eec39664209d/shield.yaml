# trial config, params {"cri.alpha": 0.5, "cri.beta": 0.75, "cri.speed_ref": 0.75, "cri.t_reaction": 0.55, "cri.a_max": 2.0, "cri.a_min": 4.5, "cri.min_reach": 3.5, "cri.lateral_lanes": 1.6, "shield.neutral_front": 0.06, "shield.conservative_front_ratio": 1.8, "shield.neutral_cri": 0.45, "shield.conservative_cri_ratio": 1.6, "shield.decay": 0.9, "shield.side_block": 0.07, "shield.floor_trigger": 0.5, "shield.floor_caution": 0.5, "shield.lead_brake": 4.5, "shield.conflict_margin": 1.2000000000000002, "shield.headway_scale": 1.2, "shield.jerk_scale": 0.7}
cri:
  alpha: 0.5  # was 0.7
  beta: 0.75  # was 0.7
  speed_ref: 0.75  # was 0.5
  epsilon: 0.001
  t_reaction: 0.55  # was 0.5
  a_max: 2.0  # was 3.0
  a_min: 4.5  # was 4.0
  n_sectors: 8
  min_reach: 3.5  # was 5.0
  lateral_lanes: 1.6  # was 1.5
  crossing_envelope: true
  crossing_angle: 45.0
  ttc_mode: paper
  conflict_horizon: 6.0
shield:
  neutral_front: 0.06  # was 0.05
  conservative_front: 0.108  # was 0.1
  neutral_cri: 0.45  # was 0.3
  conservative_cri: 0.72  # was 0.6
  decay: 0.9  # was 0.7
  front_angle: 67.5
  side_block: 0.07  # was 0.08
  lane_change_speed: 3.0
  accel_cap: {aggressive: 4.0, neutral: 2.0, conservative: 1.0}
  headway: {aggressive: 0.96, neutral: 1.44, conservative: 1.92}  # was {aggressive: 0.8, neutral: 1.2, conservative: 1.6}
  comfort_decel: {aggressive: 2.0, neutral: 2.5, conservative: 3.0}
  speed_cap_drop: {aggressive: 0.0, neutral: 0.0, conservative: 0.05}
  steer_gain: {aggressive: 1.0, neutral: 0.6, conservative: 0.3}
  jerk_limit: {aggressive: 3.5, neutral: 2.8, conservative: 2.1}  # was {aggressive: 5.0, neutral: 4.0, conservative: 3.0}
  comfort_onset: 1.0
  speed_cap_decel: 1.0
  standstill_gap: 2.0
  lead_brake: 4.5  # was 6.0
  floor_trigger: 0.5
  emergency_fraction: 0.85
  floor_caution: 0.5  # was 0.7
  path_margin: 0.3
  entering_horizon: 1.5
  entering_speed: 0.3
  jerk_brake: 10.0
  jerk_release: 5.0
  crossing_angle: 30.0
  conflict_margin: 1.2  # was 1.0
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
