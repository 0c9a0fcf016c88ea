# RL Baselines3 Zoo hyperparameters (top-level keys = registered env ids), the PPO recipe of
# docs/rl.md ("Hyperparameters").  Train with the zoo:
#   python -m rl_zoo3.train --algo ppo --env SchonfliesFTC-Residual-CTC-v0 \
#       --gym-packages schonflies_env -conf baselines/rl/configs/ppo.yml
# policy_kwargs is a string the zoo evaluates: the features extractor is imported by its
# path.  Differences from train.py (baselines/rl/configs/residual.yml): the zoo does not zero
# the actor's last layer (so the untrained agent is its base only approximately), trains on
# the registered variant's random scenarios (train.py also offers the suite's recoverable
# train split with the base-ITAE reward normalisation) and uses its own evaluation callback.
SchonfliesFTC-Residual-CTC-v0: &ppo
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_envs: 8
  n_steps: 875
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.5, ortho_init=False,
    features_extractor_class=__import__('baselines.rl.agents',
    fromlist=['ResidualFeatures']).ResidualFeatures)"

SchonfliesFTC-Residual-SMC-v0:
  <<: *ppo

SchonfliesFTC-Residual-ANFITSM-v0:
  <<: *ppo
  env_kwargs:
    injection: acceleration   # v <- v + alpha a_RL inside Eq. 35 (controllers/tdc.py)
    residual_scale: 10.0      # rad/s^2
