format: 1
target: crossing
shield: floor
params:
  v_kmh: 47.85843126593435
  cross_kmh: 14.744505929667708
  offset: 1.398335024081298
  t_ego: 2.797184776777238
  from_right: 0.0
  dropout_start: 3.1797034472530106
  dropout_len: 0.19930144028930835
  noise_pos: 0.8111359690434793
  noise_vel: 0.8048026889463369
seed: 18
robustness: -1.7799654531762399
feasible: true
oracle_plan: u=-1@0.0s
commit: d029c233750d33fd6baec68f68b92077c3ec0649
found_by:
  search: results/falsify/runs/crossing/floor/tpe-s0
  trial: 18
note: feasible failure of the floor shield on crossing; avoided by the oracle's u=-1@0.0s
