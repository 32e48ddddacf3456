format: 1
target: roundabout
shield: cri
params:
  visibility: 3.0
  scenario: 68048.0
seed: 2040
robustness: -7.862516062002549
feasible: true
oracle_plan: idm
commit: 80978795cf6129e1e3809f39cd2896665196f43b
found_by:
  search: results/falsify-roundabout-v3/runs/roundabout/cri/gp-s2
  trial: 40
note: feasible failure of the cri shield on roundabout, new at ceba40e (the crossing rule's commitment to a clear;
  no collision before it, robustness +0.20 m); avoided by the oracle's idm; fixed by creep_speed 5 -> 8 m/s (falsify
  v8, docs/falsify)
