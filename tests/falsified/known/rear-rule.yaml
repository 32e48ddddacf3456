format: 1
target: rear
shield: rule
params:
  v_kmh: 64.91596540069791
  gap: 10.81591936246761
  decel: 8.146696002197116
  t_brake: 3.085761536230403
  dropout_start: 3.3416755036014245
  dropout_len: 1.2701497643276083
  noise_pos: 0.22150907017686078
  noise_vel: 0.13869374066497311
seed: 11
robustness: -0.6568441526181332
feasible: true
oracle_plan: u=-1@3.1s
commit: 24d5045efd7a969e43b3450bd3fce3b3270c9348
found_by:
  search: results/falsify-v5-floor-rule/runs/rear/rule/tpe-s0
  trial: 11
note: feasible failure of the rule shield on rear; avoided by the oracle's u=-1@3.1s
