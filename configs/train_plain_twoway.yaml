# PPO, no CRI in the loop, on the two-way family (two-way-v0: overtaking against oncoming
# traffic, with highway-env's Kinematics observation so that visibility degrades it like the
# other families): the unshielded baseline there.
name: ppo_plain_twoway
env_id: two-way-v0
variant: plain            # plain | observation | reward | shield
seed: 0
total_timesteps: 20000    # 15 simulation frames per step
n_envs: 1
subproc: false
checkpoint_every: 5000    # a resumable checkpoint every this many steps
env_config:               # highway-env config overrides
  observation:
    type: Kinematics
ppo:                      # stable-baselines3 PPO hyperparameters (highway-env's PPO example)
  learning_rate: 0.0005
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.8
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch: [256, 256]
