# The competence study (issue 19): the plain PPO policy of the highway family (highway-fast-v0) trained
# longer. Checkpoints every 5 % of the budget are kept; 10, 25, 50 and 100 % of it are the
# competence levels (exported by scripts/competence_levels.py). The budget per family is sized
# so that the sweep of the five families and the two-way replicate runs in about 1.5 hours on 2 cores.
name: ppo_competent_highway_g095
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
  ent_coef: 0.0
  net_arch: [256, 256]
