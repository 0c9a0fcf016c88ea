"""Residual RL with Stable-Baselines3: the environment arguments, algorithms and scoring of
agents (:mod:`baselines.rl.agents`) and the training command (:mod:`baselines.rl.train`)."""
