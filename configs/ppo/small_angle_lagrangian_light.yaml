# PPO on the small preset, "angle" mode, LAGRANGIAN reward with a light energy cost (w_E = 0.1):
# r = dx / d_int - 0.1 E_diss / (F0 d_int). With w_E = 0.5 (small_angle_lagrangian.yaml) the
# reward is positive only where F0 dx / E_diss > 0.5, above every sinusoid's progress per energy,
# and PPO learned the constant push (slow, efficient); 0.1 pays for speed at any schedule whose
# progress per energy exceeds 0.1 (all sinusoids here).
# Packings 0..7 for training; `undulate evaluate` uses packings 8, 9, ... (held out).
seed: 0
n_envs: 8
n_timesteps: 65536        # 64 PPO updates of 1024 steps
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
  energy_cost_weight: 0.1
