# CRI shield configuration without ramped speed targets (the ramp ablation); otherwise as shield.yaml.
# Every key is a field of a validated dataclass; an unknown key is an error.

cri:                       # shield.params.CRIParams
  alpha: 0.7               # probabilistic-max fusion weight (paper)
  beta: 0.7                # vector-max fusion weight (paper)
  speed_ref: 0.5           # speed modulation neutrality; 0.5 keeps the modulation <= 1
  epsilon: 0.001           # [m/s] TTC stability constant
  t_reaction: 0.5          # [s] RSS reaction time
  a_max: 3.0               # [m/s^2] RSS max acceleration during the reaction
  a_min: 4.0               # [m/s^2] RSS min braking deceleration
  n_sectors: 8             # direction sectors (paper)
  min_reach: 5.0           # [m] the envelope never shrinks below this gap
  lateral_lanes: 1.5       # lateral reach in lane widths (capped at lanes - 0.5)
  crossing_envelope: true  # crossing traffic enters within its own stopping distance
  crossing_angle: 45.0     # [deg] band around 90 deg that counts as crossing
  ttc_mode: paper          # paper | extent | conflict
  conflict_horizon: 6.0    # [s] look-ahead of the conflict variant

shield:                    # shield.modes.ShieldParams
  neutral_front: 0.05      # remembered front risk -> neutral (a co-directional car alone ~0.02)
  conservative_front: 0.10 # front risk -> conservative; braking while the front is at risk now
  neutral_cri: 0.30        # remembered CRI_final -> neutral
  conservative_cri: 0.60   # remembered CRI_final -> conservative
  side_block: 0.08         # lane change blocked when the target side's risk reaches this
  lane_change_speed: 3.0   # [m/s] ego lateral speed of the prospective lane-change check
  decay: 0.7               # per-decision decay of the sector memory (risk lingers)
  front_angle: 67.5        # [deg] half-width of the front / rear cones (sectors 7, 0, 1)
  emergency_ttc: 2.5       # [s] front time to contact below which the shield brakes (0: off)
  caution_ttc: 4.0         # [s] front time to contact below which the ego never speeds up
  brake_margin: 2.0        # [m/s] braking target below the front object's speed
  brake_step: 5.0          # [m/s] smallest speed drop of a conservative braking target
  emergency_step: 6.0      # [m/s] drop of an emergency target; the largest drop of any target
  resume_step: 3.0         # [m/s] speed ramp per decision when resuming below the policy's grid
  braking_authority: true  # may brake below the policy's own speed range
  ramp_targets: false      # the ablation: speed targets applied at once
  conservative_brake: 0.5  # continuous: minimum braking when conservative and front at risk
  throttle_cap: {aggressive: 1.0, neutral: 0.5, conservative: 0.0}   # continuous
  brake_gain: {aggressive: 1.0, neutral: 1.2, conservative: 1.5}     # continuous
  steer_gain: {aggressive: 1.0, neutral: 0.6, conservative: 0.3}     # toward the risk side

reward:                    # shield.config.RewardParams (CRIReward)
  k: 0.5                   # shaping weight
  form: bonus              # penalty | potential | bonus (non-negative; recommended)
  gamma: 0.99              # discount of the potential form
