format: 1
target: crossing
shield: floor
params:
  v_kmh: 23.13633566464674
  cross_kmh: 15.997977784229747
  offset: 1.8414876926339414
  t_ego: 2.2121286696865337
  from_right: 0.0
  dropout_start: 4.912345316827918
  dropout_len: 1.2830993473112535
  noise_pos: 0.7105185572020757
  noise_vel: 0.761827187594752
seed: 2092
robustness: -3.401740955538608
feasible: true
oracle_plan: u=-1@0.0s
commit: 24d5045efd7a969e43b3450bd3fce3b3270c9348
found_by:
  search: results/falsify-v5-floor-rule/runs/crossing/floor/tpe-s2
  trial: 92
note: feasible failure of the floor shield on crossing; avoided by the oracle's u=-1@0.0s
