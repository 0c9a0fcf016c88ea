# RL Baselines3 Zoo hyperparameters for SAC (top-level keys = registered env ids); see
# ppo.yml for how the zoo reads them; the settings of residual.yml's sac section (docs/rl.md).
#   python -m rl_zoo3.train --algo sac --env SchonfliesFTC-Residual-CTC-v0 \
#       --gym-packages schonflies_env -conf baselines/rl/configs/sac.yml
SchonfliesFTC-Residual-CTC-v0: &sac
  n_timesteps: !!float 1.2e5
  policy: MlpPolicy
  n_envs: 4
  learning_rate: !!float 3e-5
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 20000
  ent_coef: 0.001
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.5,
    features_extractor_class=__import__('baselines.rl.agents',
    fromlist=['ResidualFeatures']).ResidualFeatures)"

SchonfliesFTC-Residual-SMC-v0:
  <<: *sac

SchonfliesFTC-Residual-ANFITSM-v0:
  <<: *sac
  env_kwargs:
    injection: acceleration
    residual_scale: 10.0
