# Pilot config of docs/rl.md: the residual.yml section with the suite objective
# (suite v1 recoverable train split, paper path, rewards x 1/ITAE*_base); one seed measured.
ppo:
  n_timesteps: !!float 6e5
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
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5
    ortho_init: false
    features_extractor_class: baselines.rl.agents:ResidualFeatures
  residual_init:
    zero_action: true
  reward_normalisation: base_itae
  suite_path: paper
  env_kwargs:
    scenario: suite-train-recoverable
    agent_period: 10
    residual_scale: 0.3
    reward_scale: 100.0
  per_base:
    anfitsm:
      env_kwargs:
        injection: acceleration
        residual_scale: 10.0
  eval_freq: 100000
  eval_scenarios: 8
  checkpoint_freq: 200000
