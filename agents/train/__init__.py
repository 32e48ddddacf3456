"""Training: PPO from a YAML config, sweeps over configs and seeds, the SB3 callbacks."""
