format: 1
target: intersection
shield: rule
params:
  visibility: 3.0
  scenario: 79915.0
  initial_vehicle_count: 10.0
  spawn_probability: 0.7683175057718734
seed: 5
robustness: -2.6337741279474707
feasible: true
oracle_plan: idm
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/intersection/rule/tpe-s0
  trial: 5
note: feasible failure of the rule shield on intersection; avoided by the oracle's
  idm
