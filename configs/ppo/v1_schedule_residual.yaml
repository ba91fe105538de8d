# PPO on GranularIntruder-v1 (the leaderboard's task: return = progress per energy) in
# "schedule_residual" mode: the action corrects the tuned best open-loop schedule of
# docs/leaderboard.md (triangle, omega 372 rad/s, swing 42.2 deg, bias -1.8 deg), so the
# untrained policy (action ~ 0) starts at the bar it has to beat. Packings 0..7 for training;
# `python -m agents.rl.leaderboard learned` replays the model on the held-out packings 8-23.
env_id: GranularIntruder-v1
seed: 0
n_envs: 8
n_timesteps: 100000
policy: MlpPolicy
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
checkpoint_freq: 8000
hyperparameters:
  n_steps: 250            # x 8 envs = 2000 steps per update: one episode per env
  batch_size: 500
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.995            # the return telescopes: little discounting over 250 steps
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -1.0      # residual noise ~0.37 x residual_scale in the unit box
  activation_fn: tanh
env_kwargs:
  action_mode: schedule_residual
  residual_schedule: {omega: 371.9511362438406, amplitude: 0.7373674289094443,
                      bias: -0.031027082633191816, waveform: triangle}
  residual_scale: 0.1
  omega_min: 40.0         # the schedule search's omega range
  omega_max: 500.0
  n_packings: 8
