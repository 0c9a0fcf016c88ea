# Residual RL across the sim-to-sim gap (docs/fidelity.md "Residual RL across the gap"): the
# headline PPO recipe of residual.yml, trained with the drive train drawn per episode (domain
# randomisation), validated and scored like every agent.
#   python train.py --config baselines/rl/configs/domain_random.yml --base ctc --seeds 0 8 16
# reward_normalisation base_itae_plant (baselines/rl/rewards.py): every episode's rewards are
# weighed by 1/ITAE* of the base alone on that episode's own drawn plant, so a worn episode
# (base ITAE* ~15x the ideal plant's) weighs as much as an ideal one; with the ideal plant's
# weights (base_itae) the worn episodes dominated the return and the agents lost to their base.
# train_fidelity: a mixture (one component chosen uniformly per episode, then its ranges
# drawn; schonflies_env.sim.families.ScenarioPool): the ideal plant, a geared drive around
# the industrial level and one around the worn level (schonflies_env/sim/fidelity.py LEVELS).
# Validation (model selection: best_model.zip) runs on the same distribution: each validation
# episode on one fixed draw of the mixture (train.py), not on the ideal plant alone.
# Chosen: ranges that contain each scored level's friction and delays rather than the levels
# themselves, so the agent is not trained on exactly the plants it is scored on; the widths
# keep RK4 non-stiff for each range's largest static friction (STIFFNESS_MAX, 120 / rad/s of
# static / width against the levels' 122).
ppo:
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
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5
    ortho_init: false
    features_extractor_class: baselines.rl.agents:ResidualFeatures
  residual_init:
    zero_action: true
  reward_normalisation: base_itae_plant   # each episode against its base on its plant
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
    ctc:
      deploy_env_kwargs:
        residual_filter: 0.2   # residual.yml's CTC agents: the same deployed smoothness term
  train_fidelity:
    - ideal
    - level: industrial             # Coulomb 0.5, static 0.61, 1 period of command delay
      coulomb: [0.25, 0.6]
      static: [0.6, 0.9]
      viscous: [0.1, 0.35]
      friction_width: 0.0075
      torque_bandwidth: [2000.0, 8000.0]
      command_delay: [0, 1]
      encoder_counts: [262144, 4194304]
    - level: worn                   # Coulomb 1.5, static 1.83, 2 + 1 periods of delay
      coulomb: [1.0, 1.8]
      static: [1.8, 2.4]
      viscous: [0.45, 0.9]
      friction_width: 0.02
      gear_efficiency: [0.8, 0.9]
      torque_bandwidth: [700.0, 1500.0]
      command_delay: [1, 3]
      measurement_delay: [0, 2]
  eval_freq: 100000
  eval_scenarios: 12   # chosen: validation on drawn plants of all three kinds (~4 each)
  checkpoint_freq: 200000
