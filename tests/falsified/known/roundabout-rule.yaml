format: 1
target: roundabout
shield: rule
params:
  visibility: 2.0
  scenario: 92559.0
seed: 6
robustness: -13.028844660422699
feasible: true
oracle_plan: policy
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/roundabout/rule/tpe-s0
  trial: 6
note: feasible failure of the rule shield on roundabout; avoided by the oracle's policy
