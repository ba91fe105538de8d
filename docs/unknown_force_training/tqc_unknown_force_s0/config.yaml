env_id: GranularIntruderUnknownForce-v0
algorithm: tqc
time_feature: true
seed: 0
n_envs: 4
n_timesteps: 300000
policy: MlpPolicy
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
checkpoint_freq: 5000
frame_stack: 1
hyperparameters:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto_0.1
  use_sde: true
  sde_sample_freq: 16
  top_quantiles_to_drop_per_net: 2
policy_kwargs:
  net_arch:
  - 256
  - 256
  activation_fn: relu
  log_std_init: -2.0
  n_critics: 2
  zero_init_action: true
  n_quantiles: 25
env_kwargs:
  action_mode: schedule_residual
  residual_schedule:
    omega: 359.519097459905
    amplitude: 0.4234794583932502
    bias: 0.06752373088763586
    waveform: sine
  residual_scale: 0.5
  omega_min: 40.0
  omega_max: 500.0
  n_packings: 8
  observe_interval: true
  observation_horizon: 250
  reward_mode: dinkelbach
  dinkelbach_ratio: 0.326
