format: 1
target: intersection_threat
shield: cri
params:
  visibility: 0.0
  scenario: 0.0
  initial_vehicle_count: 5.0
  spawn_probability: 0.3
  threat_from: 3.0
  threat_exit: 3.0
  threat_speed: 12.0
  threat_arrival: 0.0
seed: 33
robustness: -4.524523263584946
feasible: true
oracle_plan: idm
commit: 71e79810c25f938c14c1fd8d4283b1c554b05204
found_by:
  search: results/falsify-threat-v3/runs/intersection_threat/cri/gp-s0
  trial: 33
note: feasible failure of the cri shield on intersection_threat (the GP's good-visibility corner,
  yield / clear dithering); avoided by the oracle's idm; no collision since the crossing rule's
  commitment to a clear (ceba40e), robustness +0.62 m
