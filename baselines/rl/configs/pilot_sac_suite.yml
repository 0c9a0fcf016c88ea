# Pilot config of docs/rl.md: the residual.yml section with the suite objective
# (suite v1 recoverable train split, paper path, rewards x 1/ITAE*_base); one seed measured.
sac:
  n_timesteps: !!float 6e4
  policy: MlpPolicy
  n_envs: 4
  learning_rate: !!float 1e-4
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 5000
  ent_coef: 0.001
  policy_kwargs:
    net_arch: [128, 128]
    features_extractor_class: baselines.rl.agents:ResidualFeatures
  residual_init:
    zero_action: true
    log_std: -1.5
  reward_normalisation: base_itae
  suite_path: paper
  env_kwargs:
    scenario: suite-train-recoverable
    agent_period: 10
    residual_scale: 0.3
    reward_scale: 100.0
  eval_freq: 20000
  eval_scenarios: 8
  checkpoint_freq: 60000
