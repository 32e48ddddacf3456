format: 1
target: intersection
shield: cri
params:
  visibility: 0.0
  scenario: 63992.0
  initial_vehicle_count: 6.0
  spawn_probability: 0.8668013502297505
seed: 6
robustness: -2.6792797274977156
feasible: true
oracle_plan: policy
commit: 71e79810c25f938c14c1fd8d4283b1c554b05204
found_by:
  search: results/falsify-highway/runs/intersection/cri/tpe-s0
  trial: 6
note: feasible failure of the cri shield on intersection; avoided by the oracle's
  policy; passes since the lost gap's full braking is no longer ramped in (robustness +2.75 m)
