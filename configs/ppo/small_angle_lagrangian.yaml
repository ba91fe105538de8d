# PPO on the small preset, "angle" mode, LAGRANGIAN reward: forward progress minus a weighted
# dissipated energy, r = dx / d_int - w_E E_diss / (F0 d_int). The progress-per-energy reward of
# small_angle.yaml learned efficient but slow schedules (3.6 vs 4.5 mm/s for the best sinusoid);
# this reward pays for speed directly and charges energy at half the rate of the drive's own
# work (w_E = 0.5), so it should keep progress per energy while not losing velocity.
# Packings 0..7 for training; `undulate evaluate` uses packings 8, 9, ... (held out).
seed: 0
n_envs: 8
n_timesteps: 98304        # 96 PPO updates of 1024 steps (~3x small_angle.yaml)
policy: MlpPolicy
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
checkpoint_freq: 16384
hyperparameters:
  n_steps: 128            # x 8 envs = 1024 steps per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -0.5
  activation_fn: tanh
env_kwargs:
  action_mode: angle
  n_packings: 8
  max_episode_steps: 250  # 0.5 s of physical time
  reward_mode: lagrangian
  forward_reward_weight: 1.0
  energy_cost_weight: 0.5
