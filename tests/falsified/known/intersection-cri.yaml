format: 1
target: intersection
shield: cri
params:
  visibility: 0.0
  scenario: 63992.0
  initial_vehicle_count: 6.0
  spawn_probability: 0.8668013502297505
seed: 6
robustness: -3.2905143962590278
feasible: true
oracle_plan: policy
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/intersection/cri/tpe-s0
  trial: 6
note: feasible failure of the cri shield on intersection; avoided by the oracle's
  policy
