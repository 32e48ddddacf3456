format: 1
target: crossing
shield: cri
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
note: 'feasible failure of the cri shield on crossing: the floor''s v8 point (found by the floor''s TPE seed 3,
  trial 75, results/falsify-v8-floor-rule), which the CRI shield fails with the same robustness; its own 7,500 v8
  evaluations found none. The zone''s front jumps toward the ego in one noisy tick and the yield turns into a clear
  above creep_speed (see crossing-floor-v8); fixed by creep_speed 5 -> 8 m/s (falsify v8, docs/falsify)'
