# Issue 19's tuning on the calibration split, a candidate: configs/competence/tune/train_twoway_g095.yaml with
# collision_penalty 5 (agents.train.rewards.CollisionPenalty: two-way-v0's own reward has no crash term).
name: ppo_competent_twoway_g095_cp5
env_id: two-way-v0
variant: plain            # plain | observation | reward | shield
seed: 0
total_timesteps: 32000
n_envs: 1
subproc: false
checkpoint_every: 1600     # 5 % of the budget: every level is a kept checkpoint
collision_penalty: 5         # subtracted on the step that crashes [reward units; a step earns 0-1]
env_config:               # highway-env config overrides (as the plain two-way policy)
  observation:
    type: Kinematics
ppo:                      # the plain policies' hyperparameters (highway-env's PPO example)
  learning_rate: 0.0005
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch: [256, 256]
