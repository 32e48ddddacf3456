format: 1
target: crossing
shield: cri
params:
  v_kmh: 49.52864621083615
  cross_kmh: 46.90506309838016
  offset: 1.272290787911528
  t_ego: 3.8553834447476425
  from_right: 1.0
  dropout_start: 3.059669395916533
  dropout_len: 1.2019802112621751
  noise_pos: 0.9045076294668302
  noise_vel: 0.8008441249178935
seed: 4042
robustness: -18.061137259211275
feasible: true
oracle_plan: u=-1@0.0s
commit: 24d5045efd7a969e43b3450bd3fce3b3270c9348
found_by:
  search: results/falsify-v5/runs/crossing/cri/tpe-s4
  trial: 42
note: feasible failure of the cri shield on crossing; avoided by the oracle's u=-1@0.0s
