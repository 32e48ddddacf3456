format: 1
target: two_way
shield: rule
params:
  visibility: 2.0
  scenario: 41466.0
seed: 14
robustness: -18.247158599431252
feasible: true
oracle_plan: policy
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/two_way/rule/random-s0
  trial: 14
note: feasible failure of the rule shield on two_way; avoided by the oracle's policy
