format: 1
target: merge
shield: rule
params:
  visibility: 3.0
  scenario: 52889.0
seed: 5
robustness: -5.948347146557047
feasible: true
oracle_plan: idm
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/merge/rule/tpe-s0
  trial: 5
note: feasible failure of the rule shield on merge; avoided by the oracle's idm
