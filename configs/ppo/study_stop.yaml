# PPO study, "angle" mode under basal_rule="stop" at F0 = 0.8 N (small preset, a reduced 120 x 80 mm domain, not the paper's box).
# Lagrangian reward r = dx / d_int - 0.1 E_diss / (F0 d_int) (the light energy cost of
# small_angle_lagrangian_light.yaml). Changes against the older configs, from the diagnosis in
# docs/ppo.md: frame_stack 2 (the policy sees its last two observations, hence the direction in
# which its own force turns, so a deterministic oscillation is representable) and
# log_std_init -1.0 (sigma 0.37 instead of 0.61: the untrained stochastic policy got most of its
# speed from the exploration noise, 29 vs 4.8 mm/s for its own mean, which is the constant push).
# Seeds 0, 1, 2 (--seed); packings 0..7 for training, 8..23 held out (agents/rl/ppo_study.py).
seed: 0
n_envs: 8
n_timesteps: 24576        # 24 PPO updates of 1024 steps (98 episodes of 250 steps)
policy: MlpPolicy
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
checkpoint_freq: 8192     # plus the untrained policy at step 0
frame_stack: 2
hyperparameters:
  n_steps: 128            # x 8 envs = 1024 steps per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 1.0e-3     # 3e-4 gave approx_kl ~0.005 and clip_fraction 3-6% per update: too small a step for 24 updates
  gamma: 0.99             # horizon 1/(1-gamma) = 100 steps = 0.2 s = the jam window; truncation at 250 is bootstrapped
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.0
  activation_fn: tanh
env_kwargs:
  action_mode: angle
  n_packings: 8
  max_episode_steps: 250  # 0.5 s of physical time
  reward_mode: lagrangian
  forward_reward_weight: 1.0
  energy_cost_weight: 0.1
  basal_rule: stop        # the paper's sentence as written: the drive alone leaves the intruder in its creep
  F0: 0.8
