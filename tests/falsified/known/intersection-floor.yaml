format: 1
target: intersection
shield: floor
params:
  visibility: 1.0
  scenario: 58795.0
  initial_vehicle_count: 10.0
  spawn_probability: 0.5132046988581193
seed: 12
robustness: -4.33128135514541
feasible: true
oracle_plan: idm
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/intersection/floor/tpe-s0
  trial: 12
note: feasible failure of the floor shield on intersection; avoided by the oracle's
  idm
