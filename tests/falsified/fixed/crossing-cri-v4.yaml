format: 1
target: crossing
shield: cri
params:
  v_kmh: 40.670778537881475
  cross_kmh: 16.184126284230533
  offset: 1.856435391226081
  t_ego: 5.3468616962616915
  from_right: 0.0
  dropout_start: 1.0538126315134655
  dropout_len: 0.897561142105881
  noise_pos: 0.04422693311705725
  noise_vel: 0.8235584584032927
seed: 2037
robustness: -4.609798592376548
feasible: true
oracle_plan: u=-1@0.0s
commit: eb2be59ef75c54fddf514fa46a236778b8c098cd
found_by:
  search: results/falsify-v4/runs/crossing/cri/tpe-s2
  trial: 37
note: feasible failure of the cri shield on crossing; avoided by the oracle's u=-1@0.0s
