format: 1
target: intersection_threat
shield: cri
params:
  visibility: 2.0
  scenario: 10997.0
  initial_vehicle_count: 10.0
  spawn_probability: 0.6147545664986827
  threat_from: 1.0
  threat_exit: 2.0
  threat_speed: 10.455754296290532
  threat_arrival: 6.103926327947063
seed: 19
robustness: -2.9214388100566886
feasible: true
oracle_plan: policy
commit: faaed8a751d382c6a7eb1f7bb11b37346e2b6ce9
found_by:
  search: results/falsify-threat/runs/intersection_threat/cri/tpe-s0
  trial: 19
note: feasible failure of the cri shield on intersection_threat; avoided by the oracle's
  policy; still fails with the pull-away (-1.34 -> -2.91 m) and the unramped lost-gap brake (-2.92 m)
