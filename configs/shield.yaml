# CRI shield configuration: the CRI parameters, the mode thresholds and the control rules.
# Every key is a field of a validated dataclass; an unknown key is an error.

cri:                       # shield.cri.params.CRIParams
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

shield:                    # shield.filter.params.ShieldParams (the control-rate shield, docs/filter.md)
  # --- mode selection from the CRI (the paper's M(r*, theta*)) ---
  neutral_front: 0.05      # remembered front risk -> neutral (a co-directional car alone ~0.02)
  conservative_front: 0.10 # remembered front risk -> conservative
  neutral_cri: 0.30        # remembered CRI_final -> neutral
  conservative_cri: 0.60   # remembered CRI_final -> conservative
  decay: 0.7               # decay of the sector memory per second (risk lingers)
  front_angle: 67.5        # [deg] half-width of the front / rear cones (sectors 7, 0, 1)
  side_block: 0.08         # lane change blocked when the target side's risk reaches this
  lane_change_speed: 3.0   # [m/s] ego lateral speed of the prospective lane-change check
  # --- comfort envelope per mode (the paper's control adaptation) ---
  accel_cap: {aggressive: 4.0, neutral: 2.0, conservative: 1.0}        # [m/s^2]
  headway: {aggressive: 0.8, neutral: 1.2, conservative: 1.6}          # [s] to what is in the path
  comfort_decel: {aggressive: 2.0, neutral: 2.5, conservative: 3.0}    # [m/s^2] comfort braking
  speed_cap_drop: {aggressive: 0.0, neutral: 0.0, conservative: 0.05}  # risk out of the path
  steer_gain: {aggressive: 1.0, neutral: 0.6, conservative: 0.3}       # toward the risk side
  jerk_limit: {aggressive: 5.0, neutral: 4.0, conservative: 3.0}       # [m/s^3] applied accel (highway-env)
  comfort_onset: 1.0       # [m/s^2] comfort braking starts at this need
  speed_cap_decel: 1.0     # [m/s^2] deceleration toward a mode's speed cap
  # --- kinematic floor (every mode, every decider) ---
  standstill_gap: 2.0      # [m] gap kept to a stopped object ahead
  lead_brake: 6.0          # [m/s^2] braking assumed of an object ahead (harder observed: that)
  floor_trigger: 0.5       # brake at this fraction of the braking capability needed
  emergency_fraction: 0.85 # full braking, no jerk bound, from this fraction
  floor_caution: 0.7       # no acceleration from this fraction of the trigger
  path_margin: 0.3         # [m] lateral gap to the ego's path that counts as in it
  squeeze_margin: 0.15     # [m] a stopped object clear of the ego's corridor by this much (but within path_margin) is passed...
  squeeze_speed: 2.0       # [m/s] ...at this speed instead of held behind; 0 off
  entering_horizon: 1.5    # [s] an object reaching the path within this time is entering it
  entering_speed: 0.3      # [m/s] lateral closing speed below which nothing is entering
  opening_std_k: 2.0       # [-] a lead pulls away only when faster by 0.5 m/s + this many standard errors of its velocity
  jerk_brake: 10.0         # [m/s^3] how fast the upper bound may fall (not in an emergency)
  jerk_release: 5.0        # [m/s^3] how fast it may rise again
  pull_away_speed: 2.0     # [m/s] below it the rise and the mode's jerk bound are at least pull_away_jerk
  pull_away_jerk: 20.0     # [m/s^3] a start from a hold is not ramped into a crawl
  # --- crossing conflicts: yield or clear ---
  crossing_angle: 30.0     # [deg] headings between this and 180 minus this are crossing traffic
  conflict_margin: 1.0     # [s] time margin between the two occupancies of a conflict zone
  conflict_std_k: 2.0      # [-] standard errors of an object's velocity estimate that widen its occupancy window
  conflict_horizon: 6.0    # [s] conflicts further away in time are ignored
  yield_gap: 2.0           # [m] stop this far before the zone when yielding
  creep_speed: 8.0         # [m/s] below it a lost yield gap brakes fully (short of the zone)
  clear_accel: 1.0         # [m/s^2] to clear a zone; the least kept inside another car's path
  yield_emergency: true    # a yield needing emergency_fraction of the braking brakes fully, without the jerk bound
  commit_time: 1.0         # [s] a clear decided too late to yield holds while the ego can still leave first
  entry_yield_decel: 0.0   # [m/s^2] 0 off: yield at the junction entry (docs/filter.md; no gain on calibration)
  stay_behind: true        # a crossing reached only after the other car left caps the acceleration
  exit_beyond_horizon: true # a crossing car still in the path at the horizon's end: no known exit (yield = stop)
  # --- lane changes (kinematic gap check) ---
  lane_gap_time: 0.5       # [s] gap to keep in the target lane, in seconds of ego speed
  lane_ttc: 3.0            # [s] time to contact in the target lane that refuses a lane change
  unseen_speed: 1.0        # with a sight: a car unseen just beyond it behind, at this x the speed limit, refuses a lane change it would reach within lane_ttc
  # --- object permanence and time ---
  track_horizon: 2.0       # [s] a vanished object is kept this long, coasted from its last sighting
  track_window: 0.4        # [s] time base of the object acceleration and yaw-rate estimates
  track_coast_accel: true  # coast with the last acceleration estimate (stopping); false: constant velocity
  track_noise_k: 2.0       # [-] the acceleration slope is shrunk by this many standard errors
  track_smooth_coast: true # coast from the window's mean sighted position (carried to the last sighting); false: the last one
  track_smooth_seen: true  # fit a sighted object's position and velocity over track_window; false: as seen
  track_coast_brake: 6.0   # [m/s^2] a lead that vanished ahead coasts braking at least this (0: its own estimate)
  track_coast_others: false # other vanished objects (crossing, oncoming) coast at constant speed; true: with their fitted deceleration
  control_dt: 0.1          # [s] tick period assumed when scenes carry no time

reward:                    # shield.wrappers.config.RewardParams (CRIReward)
  k: 0.5                   # shaping weight
  form: bonus              # penalty | potential | bonus (non-negative; recommended)
  gamma: 0.99              # discount of the potential form
