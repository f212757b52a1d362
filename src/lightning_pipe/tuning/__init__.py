"""Optuna tuning of the oracle's energy weights against SLAM performance."""
