format: 1
target: crossing
shield: cri
params:
  v_kmh: 32.612871810462565
  cross_kmh: 19.177154612926913
  offset: 1.553719507116057
  t_ego: 2.90259341604185
  from_right: 0.0
  dropout_start: 3.280994029165348
  dropout_len: 0.004847293899788718
  noise_pos: 0.5452474240368627
  noise_vel: 0.8525714327931735
seed: 21
robustness: -4.2229950674320476
feasible: true
oracle_plan: u=-1@0.0s
commit: 0b235b79d5e0e15ad8c8347946583c60fc119be1
found_by:
  search: /tmp/wt17/results/falsify/runs/crossing/cri/tpe-s0
  trial: 21
note: "was a feasible failure of the cri shield on crossing (found by the campaign at 0b235b7); no collision since issue 15's prediction: the crossing car is tested against the ego's path in space and time as a hypothesis, and its occupancy interval is interpolated"
