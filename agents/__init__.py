"""PPO training, evaluation, metrics, statistics, the report and the CLI."""
