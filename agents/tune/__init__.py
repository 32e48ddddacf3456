"""Tuning: Optuna over the CRI's and the shield's parameters on the calibration split."""
