"""Train a residual RL agent with Stable-Baselines3: the project's training command.

    python train.py --algo ppo --base ctc --timesteps 2000000 --out runs/ppo_ctc

A thin entry point over :mod:`baselines.rl.train` (``python train.py --help``).
"""

from baselines.rl.train import main

if __name__ == "__main__":
    raise SystemExit(main())
