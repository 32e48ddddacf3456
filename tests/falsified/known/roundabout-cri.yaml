format: 1
target: roundabout
shield: cri
params:
  visibility: 3.0
  scenario: 72935.0
seed: 16
robustness: -4.692003560099973
feasible: true
oracle_plan: idm
commit: ceba40e56219595c72226203b4750ad7baa9c9d0
found_by:
  search: results/falsify-highway/runs/roundabout/cri/tpe-s0
  trial: 16
note: feasible failure of the cri shield on roundabout; avoided by the oracle's idm
