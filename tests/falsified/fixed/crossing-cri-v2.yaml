format: 1
target: crossing
shield: cri
params:
  v_kmh: 20.83954001520726
  cross_kmh: 21.35720857175565
  offset: 1.804627514226042
  t_ego: 2.0555349927994135
  from_right: 1.0
  dropout_start: 0.3648743788935721
  dropout_len: 0.8101476330994601
  noise_pos: 0.19357499363397557
  noise_vel: 0.10129421678888018
seed: 137
robustness: -2.8370505910035435
feasible: true
oracle_plan: u=-1@0.0s
commit: caec7014a4ec9dc755b8b8818fbcbaa1fd3b6972
found_by:
  search: results/falsify-v2/runs/crossing/cri/tpe-s0
  trial: 137
note: feasible failure of the cri shield on crossing; avoided by the oracle's u=-1@0.0s; no collision since d029c23 (a vanished object coasts from its window's mean position)
