format: 1
target: intersection
shield: floor
params:
  visibility: 1.0
  scenario: 58795.0
  initial_vehicle_count: 10.0
  spawn_probability: 0.5132046988581193
seed: 12
robustness: -3.2397829682652017
feasible: true
oracle_plan: idm
commit: 71e79810c25f938c14c1fd8d4283b1c554b05204
found_by:
  search: results/falsify-highway/runs/intersection/floor/tpe-s0
  trial: 12
note: feasible failure of the floor shield on intersection; avoided by the oracle's
  idm; still fails with the pull-away and the unramped lost-gap brake (-2.67 -> -3.24 m)
