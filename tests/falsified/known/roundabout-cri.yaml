format: 1
target: roundabout
shield: cri
params:
  visibility: 3.0
  scenario: 72935.0
seed: 16
robustness: -4.677655213230312
feasible: true
oracle_plan: idm
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/roundabout/cri/tpe-s0
  trial: 16
note: feasible failure of the cri shield on roundabout; avoided by the oracle's idm
