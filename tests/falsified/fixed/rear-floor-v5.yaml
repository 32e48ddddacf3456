format: 1
target: rear
shield: floor
params:
  v_kmh: 75.94342421733276
  gap: 6.832671014052064
  decel: 7.774271502804011
  t_brake: 0.5648871431889757
  dropout_start: 1.0378032396392025
  dropout_len: 0.020754123578222594
  noise_pos: 0.5093840685734885
  noise_vel: 0.35370464243214994
seed: 3088
robustness: -0.04340212668427029
feasible: true
oracle_plan: u=-1@0.6s
commit: 24d5045efd7a969e43b3450bd3fce3b3270c9348
found_by:
  search: results/falsify-v5-floor-rule/runs/rear/floor/random-s3
  trial: 88
note: feasible failure of the floor shield on rear; avoided by the oracle's u=-1@0.6s
