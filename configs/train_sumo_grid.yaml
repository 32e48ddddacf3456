# PPO, no CRI in the loop, on SUMO's urban grid family (issue 16): the policy the study's SUMO
# conditions shield. One env: libsumo runs one simulation per process.
name: ppo_sumo_grid
env_id: SumoGrid-v0
variant: plain            # plain | observation | reward | shield
seed: 0
total_timesteps: 20000    # 0.1 s SUMO steps: about 55 minutes of driving
n_envs: 1
subproc: false
checkpoint_every: 5000    # a resumable checkpoint every this many steps
env_config:               # envs.sumo.SumoConfig overrides
  discrete: true          # highway-env's meta-actions
  collision_reward: -5.0
ppo:                      # stable-baselines3 PPO hyperparameters
  learning_rate: 0.0005
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.98             # 0.8 per second at 10 steps a second (highway-env's example at 1 Hz)
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  net_arch: [256, 256]
