format: 1
target: crossing
shield: floor
params:
  v_kmh: 26.07252123311261
  cross_kmh: 13.87164119082287
  offset: 1.7845114344362294
  t_ego: 2.445642620629931
  from_right: 0.0
  dropout_start: 5.035393519454489
  dropout_len: 1.289108285216604
  noise_pos: 0.688012419996489
  noise_vel: 0.7069860215551351
seed: 2040
robustness: -3.748849309387705
feasible: true
oracle_plan: u=-1@0.0s
commit: eb2be59ef75c54fddf514fa46a236778b8c098cd
found_by:
  search: results/falsify-v4-floor-rule/runs/crossing/floor/tpe-s2
  trial: 40
note: feasible failure of the floor shield on crossing; avoided by the oracle's u=-1@0.0s
