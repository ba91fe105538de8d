env_id: GranularIntruder-v1
seed: 3
n_envs: 8
n_timesteps: 100000
policy: MlpPolicy
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
checkpoint_freq: 8000
frame_stack: 1
hyperparameters:
  learning_rate: 0.0003
  n_steps: 250
  batch_size: 500
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch:
  - 64
  - 64
  activation_fn: tanh
  log_std_init: -1.0
env_kwargs:
  action_mode: schedule_residual
  residual_schedule:
    omega: 371.9511362438406
    amplitude: 0.7373674289094443
    bias: -0.031027082633191816
    waveform: triangle
  residual_scale: 0.1
  omega_min: 40.0
  omega_max: 500.0
  n_packings: 8
