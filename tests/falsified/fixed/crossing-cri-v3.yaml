format: 1
target: crossing
shield: cri
params:
  v_kmh: 23.098918397564322
  cross_kmh: 18.995513339348
  offset: 1.976957760427471
  t_ego: 2.0044940824353086
  from_right: 1.0
  dropout_start: 0.24775161862065037
  dropout_len: 0.9297713678877518
  noise_pos: 0.26023319291334396
  noise_vel: 0.03272710584778209
seed: 218
robustness: -1.5824287017880383
feasible: true
oracle_plan: u=-1@0.0s
commit: f216ae591627aeb777161af189921fe02a377758
found_by:
  search: results/falsify-v3/runs/crossing/cri/tpe-s0
  trial: 218
note: feasible failure of the cri shield on crossing; avoided by the oracle's u=-1@0.0s
