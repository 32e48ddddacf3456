format: 1
target: rear
shield: cri
params:
  v_kmh: 21.91348368310248
  gap: 12.078105969351396
  decel: 3.9410824673717393
  t_brake: 1.9493021613853663
  dropout_start: 1.8255974839838167
  dropout_len: 1.485789289468285
  noise_pos: 0.35404171617038516
  noise_vel: 0.9077027032032675
seed: 4078
robustness: -0.7737591498346476
feasible: true
oracle_plan: u=-1@2.0s
commit: f216ae591627aeb777161af189921fe02a377758
found_by:
  search: results/falsify-v3/runs/rear/cri/random-s4
  trial: 78
note: feasible failure of the cri shield on rear; avoided by the oracle's u=-1@2.0s
