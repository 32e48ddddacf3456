format: 1
target: rear
shield: floor
params:
  v_kmh: 77.81976563006177
  gap: 22.87142682833422
  decel: 7.542075266578652
  t_brake: 2.351132219135166
  dropout_start: 3.408267366563594
  dropout_len: 1.3883949574389916
  noise_pos: 0.07103605819788694
  noise_vel: 0.08712929970154071
seed: 1
robustness: -2.224726218301176
feasible: true
oracle_plan: u=-1@2.4s
commit: 8c45cae1cb8f3b3f43c631529ddf4278f9ab766e
found_by:
  search: results/falsify/runs/rear/floor/tpe-s0
  trial: 1
note: feasible failure of the floor shield on rear; avoided by the oracle's u=-1@2.4s
