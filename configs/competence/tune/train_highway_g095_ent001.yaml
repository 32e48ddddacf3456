# Issue 19's tuning on the calibration split, a second highway candidate: configs/competence/train_highway.yaml
# (gamma 0.95) with an entropy bonus of 0.01 (instead of 0.0). The gamma-0.95 policy holds SLOWER in
# 96-100 % of its decisions (scripts/policy_actions.py): its action distribution collapsed onto one
# meta-action; an entropy bonus is PPO's usual guard against that. Same budget, seed and checkpoints.
name: ppo_competent_highway_g095_ent001
env_id: highway-fast-v0
variant: plain            # plain | observation | reward | shield
seed: 0
total_timesteps: 32000
n_envs: 1
subproc: false
checkpoint_every: 1600     # 5 % of the budget: every level is a kept checkpoint
env_config: {}            # highway-env config overrides
ppo:                      # the plain policies' hyperparameters (highway-env's PPO example) but gamma
  learning_rate: 0.0005
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.95              # chosen on the calibration split (issue 19): 0.8 collided in 10 of 24, 0.95 in 4
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01           # PPO entropy bonus (SB3 default 0.0): against the collapse onto one meta-action
  net_arch: [256, 256]
