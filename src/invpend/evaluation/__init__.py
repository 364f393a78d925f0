"""Closed loops of any controller and what they measure: simulation, metrics, robustness maps, the MuJoCo engine."""
