format: 1
target: rear
shield: cri
params:
  v_kmh: 34.289826239463665
  gap: 7.3190158450697265
  decel: 5.858413503442144
  t_brake: 1.0698612343368639
  dropout_start: 1.8352171477842583
  dropout_len: 0.8126929300330519
  noise_pos: 0.7777980851576849
  noise_vel: 0.7575958007330338
seed: 1032
robustness: -1.021886042621936
feasible: true
oracle_plan: u=-1@1.1s
commit: eb2be59ef75c54fddf514fa46a236778b8c098cd
found_by:
  search: results/falsify-v4/runs/rear/cri/tpe-s1
  trial: 32
note: feasible failure of the cri shield on rear; avoided by the oracle's u=-1@1.1s
