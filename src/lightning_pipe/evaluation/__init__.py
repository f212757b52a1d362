"""Trajectory metrics (ATE, trajectory ratio C, WRMSE, light, power) and their aggregation."""
