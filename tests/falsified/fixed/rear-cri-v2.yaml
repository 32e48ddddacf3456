format: 1
target: rear
shield: cri
params:
  v_kmh: 31.043684475952066
  gap: 40.912996471410985
  decel: 7.948971776311124
  t_brake: 2.8566375172575924
  dropout_start: 5.346007582416545
  dropout_len: 1.4015162057482133
  noise_pos: 0.8678040433637445
  noise_vel: 0.609656061046808
seed: 188
robustness: -3.117795950992391
feasible: true
oracle_plan: u=-1@2.9s
commit: caec7014a4ec9dc755b8b8818fbcbaa1fd3b6972
found_by:
  search: results/falsify-v2/runs/rear/cri/tpe-s0
  trial: 188
note: feasible failure of the cri shield on rear; avoided by the oracle's u=-1@2.9s; no collision since d029c23 (a vanished object coasts from its window's mean position)
