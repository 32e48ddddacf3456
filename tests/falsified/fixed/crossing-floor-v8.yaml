format: 1
target: crossing
shield: floor
params:
  v_kmh: 43.697255012176306
  cross_kmh: 21.13605130825247
  offset: 1.5719547332890884
  t_ego: 2.3774401906254683
  from_right: 1.0
  dropout_start: 4.754806026061713
  dropout_len: 0.1312215329378658
  noise_pos: 0.8904285634166764
  noise_vel: 0.7430236539553405
seed: 3075
robustness: -7.429228179362144
feasible: true
oracle_plan: u=-1@0.0s
commit: 0f9cf6ab67f5f725485e6145bbe146d6fcacde5c
found_by:
  search: results/falsify-v8-floor-rule/runs/crossing/floor/tpe-s3
  trial: 75
note: 'feasible failure of the floor shield on crossing (falsify v8, the floor''s TPE seed 3): a 44 km/h ego yielding
  to a 21 km/h car from the right under 0.89 m / 0.74 m/s of noise; at 1.9 s the zone''s front jumps 6.5 -> 3.7
  m in one tick, stopping yield_gap before it needs 10.8 m/s^2 > 9, so the rule clears (''too late to yield'') at
  6.1 m/s, above creep_speed 5, though full braking would still stop 1.6 m short of the zone; avoided by full braking
  from the start; fixed by creep_speed 5 -> 8 m/s (falsify v8, docs/falsify)'
