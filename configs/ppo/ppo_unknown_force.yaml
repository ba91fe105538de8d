# PPO on GranularIntruderUnknownForce-v0 (v1's task at phi = 0.80 with the drive force F0 drawn
# per episode from 0.5, 0.8, 1.5 N and not observed: the observed forces and drive work are in
# units of 0.8 N whatever the drawn F0) in "schedule_residual" mode: the action corrects the
# robust schedule of docs/force_search/mixture/best.json (the open-loop schedule tuned on the
# mixture of the three forces at phi = 0.80: sine, omega 360 rad/s, swing 24.3 deg, bias 3.9 deg),
# and the untrained policy plays exactly that schedule (zero_init_action: action 0 is the base).
# The remaining time of the 250-step episode is observed (time_feature). Packings 0..7 for
# training. Same env and residual as tqc_unknown_force.yaml.
algorithm: ppo
env_id: GranularIntruderUnknownForce-v0
seed: 0
n_envs: 8
n_timesteps: 300000
policy: MlpPolicy
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
checkpoint_freq: 5000
time_feature: true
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
  zero_init_action: true
env_kwargs:
  action_mode: schedule_residual
  residual_schedule: {omega: 359.519097459905, amplitude: 0.4234794583932502,
                      bias: 0.06752373088763586, waveform: sine}
  # a = +-1 moves the schedule by +-0.5 of its box: the bias by +-30 deg (the box is
  # [-30, 30] deg, 60 deg wide), the swing by +-45 deg (box [0, 90] deg) and omega by a factor
  # 12.5 ** 0.5 = 3.5 (box [40, 500] rad/s, log scale); clipped to the box
  residual_scale: 0.5
  omega_min: 40.0         # the schedule search's omega range
  omega_max: 500.0
  n_packings: 8
  # the recipe whose objective is the score: the interval just played is observed (the net
  # contact force on the intruder, the interval's progress and drive work, t/T, the previous
  # action, the schedule played), and the reward is Dinkelbach's F0 dx - lambda E per step (the
  # drawn F0) with lambda = the base schedule's ratio on the training packings under the three
  # forces (0.326, its search's best)
  observe_interval: true
  observation_horizon: 250
  reward_mode: dinkelbach
  dinkelbach_ratio: 0.326
