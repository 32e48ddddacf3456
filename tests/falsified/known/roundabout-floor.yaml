format: 1
target: roundabout
shield: floor
params:
  visibility: 3.0
  scenario: 4460.0
seed: 13
robustness: -3.131712195874844
feasible: true
oracle_plan: idm
commit: 061332f137d8b3c35683190d0e9f80b9a2aaf6aa
found_by:
  search: results/falsify-highway/runs/roundabout/floor/tpe-s0
  trial: 13
note: feasible failure of the floor shield on roundabout; avoided by the oracle's idm; still fails with creep_speed
  8 (robustness -3.13 -> -3.20 m, the recorded value since); still fails with the pull-away and the unramped lost-gap brake (-3.20 -> -3.13 m)
