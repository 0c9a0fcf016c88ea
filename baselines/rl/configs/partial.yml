# Partial observability (docs/rl.md "Partial observability"): beside the MLP PPO of
# residual.yml, a frame-stacked PPO (the agent sees its last 4 observations, 8 ms) and a
# recurrent PPO (sb3-contrib RecurrentPPO, an LSTM), on the best base (ANFITSM-TDE, the
# recipe's acceleration injection), everything else as residual.yml's ppo section.
#   python train.py --config baselines/rl/configs/partial.yml --algo ppo --base anfitsm ...
#   python train.py --config baselines/rl/configs/partial.yml --algo recurrentppo --base anfitsm ...
# The MLP PPO at the same budget: residual.yml with --timesteps 200000 --eval-freq 50000.
ppo: &ppo  # frame-stacked
  n_timesteps: !!float 2e5   # the budget of the comparison (docs/rl.md), not the recipe's 1M
  policy: MlpPolicy
  frame_stack: 4             # 4 agent steps = 8 ms of history (VecFrameStack)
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
    features_extractor_class: baselines.rl.agents:StackedResidualFeatures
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
  eval_freq: 50000
  eval_scenarios: 8
  checkpoint_freq: 200000

recurrentppo:
  <<: *ppo
  # chosen for the CPU budget: an LSTM PPO update runs at ~43 agent steps/s here with the
  # MLP's 10 epochs and 64 units (against ~400 for the MLP), so 5 epochs, 32 units, 60k steps
  n_timesteps: !!float 6e4
  n_epochs: 5
  eval_freq: 20000
  frame_stack: 1
  policy: MlpLstmPolicy
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5
    ortho_init: false
    lstm_hidden_size: 32       # chosen: small, one layer (the MLP's width is in net_arch)
    n_lstm_layers: 1
    shared_lstm: false
    enable_critic_lstm: true
    features_extractor_class: baselines.rl.agents:ResidualFeatures
