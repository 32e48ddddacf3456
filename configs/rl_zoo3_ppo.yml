highway-fast-v0:
  n_timesteps: 20000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 64
  learning_rate: 0.0005
  gamma: 0.8
  env_wrapper:
    - shield.wrappers.CRIShield:
        config: configs/shield.yaml
    - shield.wrappers.CRIObservation
  callback:
    - agents.train.callbacks.SafetyCallback
