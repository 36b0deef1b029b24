"""Reinforcement-learning baselines the imitation results are compared with (paper 4.1)."""
