format: 1
target: crossing
shield: rule
params:
  v_kmh: 41.95254015709299
  cross_kmh: 38.60757465489678
  offset: 0.4110535042865755
  t_ego: 4.179532731987587
  from_right: 0.0
  dropout_start: 3.8753646783999365
  dropout_len: 0.6563808168940388
  noise_pos: 0.8917730007820798
  noise_vel: 0.9636627605010293
seed: 0
robustness: -13.944158292035016
feasible: true
oracle_plan: u=-1@0.0s
commit: 24d5045efd7a969e43b3450bd3fce3b3270c9348
found_by:
  search: results/falsify-v5-floor-rule/runs/crossing/rule/tpe-s0
  trial: 0
note: feasible failure of the rule shield on crossing; avoided by the oracle's u=-1@0.0s
