# Residual RL on SchonfliesFTC-v0, in the style of rl-baselines3-zoo's hyperparams/*.yml:
# one section per algorithm.  Keys other than the SB3 constructor arguments:
#   n_timesteps, policy, n_envs      as in rl-zoo (n_timesteps: agent steps, all envs)
#   env_kwargs                       gym.make keywords (trajectory: TrajectoryConfig fields)
#   per_base                         overrides for one base controller (mappings merged key
#                                    by key); train.py --base picks the entry
#   eval_freq, eval_scenarios        validation (baselines/suites/heldout.py) every eval_freq steps
#   checkpoint_freq                  model (+ replay buffer) every checkpoint_freq steps
#   residual_init                    zero_action: the untrained agent == its base;
#                                    log_std: SAC's initial pre-tanh log sigma
#   action_noise_std                 TD3's Gaussian exploration noise (on a_RL)
#   reward_normalisation             none | base_itae | base_itae_plant (baselines/rl/rewards.py):
#                                    rewards x 1/ITAE*_base(scenario) of the
#                                    training scenario (needs env_kwargs.scenario:
#                                    suite-train-recoverable; the env's reward stays -ITAE)
#   suite_path                       path of the suite's episodes (paper, high-psi, low-psi)
#   deploy_env_kwargs                env_kwargs of the deployed agent only (validation and
#                                    the leaderboard), e.g. residual_filter: the agent is
#                                    trained without them
#   frame_stack                      n > 1: the agent observes its last n observations
# env_kwargs.scenario: random (taxonomy draws) or suite-train-recoverable (suite v1's train
# split, recoverable track, on suite_path; validation on its validation split).
# policy_kwargs: features_extractor_class as "module:Class", activation_fn by name.
# Every choice, and the pilot runs behind it, is in docs/rl.md ("Hyperparameters").

ppo:  # the headline recipe (docs/rl.md "Headline agents": 3 seeds per base)
  n_timesteps: !!float 1e6   # ~7-8 min of one core here; validation still improving at 1M
  policy: MlpPolicy
  n_envs: 8
  n_steps: 875          # half an episode (1750 agent steps) per env: 7000 steps per update
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98           # 50 agent steps = 0.1 s credit horizon
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -1.5  # sigma = 0.22 on a_RL: ±2 N m of noise on CTC
    ortho_init: false
    features_extractor_class: baselines.rl.agents:ResidualFeatures
  residual_init:
    zero_action: true
  reward_normalisation: base_itae   # every training scenario weighs the same (docs/rl.md)
  suite_path: paper
  env_kwargs:
    scenario: suite-train-recoverable
    agent_period: 10      # 2 ms (the environment's default)
    residual_scale: 0.3   # ±9 N m (the environment's default)
    reward_scale: 100.0
  per_base:
    anfitsm:
      env_kwargs:
        injection: acceleration   # v <- v + α a_RL inside Eq. 35 (rad/s², independent of M~)
        residual_scale: 10.0      # ±10 rad/s²
      # no smoothness term: admissible without one (docs/rl.md "One rule for everyone")
    ctc:
      # the smoothness term: the agent is deployed (validated and scored) behind a 0.2 s low
      # pass on its residual; the residual's own change per period is then
      # <= (1 - exp(-L/T_f)) 2 α τ_max = 0.018 N m < the 0.03 N m budget whatever the
      # policy (without it: 0.30-0.40 N m, ~13x the budget).  Trained without it: training
      # through the filter learns ~4x slower (docs/rl.md "One rule for everyone").
      deploy_env_kwargs:
        residual_filter: 0.2
  eval_freq: 100000
  eval_scenarios: 8
  checkpoint_freq: 200000

sac:  # the SAC recipe of the headline comparison (docs/rl.md: SAC vs PPO, 3 settings tried)
  n_timesteps: !!float 1.2e5   # the CPU time of the PPO recipe's 1M steps (~260-290 s here)
  policy: MlpPolicy
  n_envs: 4
  learning_rate: !!float 3e-5  # 1e-4 degraded the base; 3e-5 and a longer warm-up did best
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 20000  # warm-up on the (zero) policy, not uniform actions (agents.py)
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
  per_base:
    anfitsm:
      env_kwargs:
        injection: acceleration
        residual_scale: 10.0
  eval_freq: 20000
  eval_scenarios: 8
  checkpoint_freq: 120000

tqc:  # sb3-contrib's TQC on the SAC recipe, with n-step returns (docs/rl.md: off-policy)
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  n_envs: 4
  learning_rate: !!float 3e-5  # SAC's (1e-4 degraded the base there)
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 20000
  n_steps: 5            # chosen: 5-step returns carry a 10 ms error's cost back 5 agent steps
  ent_coef: 0.001
  top_quantiles_to_drop_per_net: 2  # TQC's default: the overestimation control
  policy_kwargs:
    net_arch: [128, 128]
    n_quantiles: 25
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
  per_base:
    anfitsm:
      env_kwargs:
        injection: acceleration
        residual_scale: 10.0
    ctc:
      deploy_env_kwargs:
        residual_filter: 0.2   # PPO's smoothness term on CTC: one rule for every algorithm
  eval_freq: 20000
  eval_scenarios: 8
  checkpoint_freq: 100000

td3:
  n_timesteps: !!float 4e5
  policy: MlpPolicy
  n_envs: 4
  learning_rate: !!float 1e-4
  buffer_size: 400000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 10000
  action_noise_std: 0.1
  policy_kwargs:
    net_arch: [128, 128]
    features_extractor_class: baselines.rl.agents:ResidualFeatures
  residual_init:
    zero_action: true
  env_kwargs:
    scenario: random
    agent_period: 10
    residual_scale: 0.3
    reward_scale: 100.0
  per_base:
    anfitsm:
      env_kwargs:
        residual_scale: 0.001
  eval_freq: 20000
  eval_scenarios: 6
  checkpoint_freq: 20000
