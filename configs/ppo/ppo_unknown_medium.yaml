# PPO on GranularIntruderUnknownMedium-v0 (v1's task in a medium drawn per episode from
# phi = 0.79, 0.80, 0.805 and not observed) in "schedule_residual" mode: the action corrects the
# robust schedule of docs/unknown_medium_search/mixture/best.json (the open-loop schedule tuned on
# the mixture of media: triangle, omega 403 rad/s, swing 25.6 deg, bias 0.1 deg), and the
# untrained policy plays exactly that schedule (zero_init_action: action 0 is the base). The
# remaining time of the 250-step episode is observed (time_feature). Packings 0..7 for training.
# Same env and residual as sac_unknown_medium.yaml and tqc_unknown_medium.yaml.
algorithm: ppo
env_id: GranularIntruderUnknownMedium-v0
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
  residual_schedule: {omega: 403.3485470193891, amplitude: 0.44683399377064026,
                      bias: 0.0017837669531577394, waveform: triangle}
  # a = +-1 moves the schedule by +-0.5 of its box: the bias by +-30 deg (the box is
  # [-30, 30] deg, 60 deg wide), the swing by +-45 deg (box [0, 90] deg) and omega by a factor
  # 12.5 ** 0.5 = 3.5 (box [40, 500] rad/s, log scale); clipped to the box
  residual_scale: 0.5
  omega_min: 40.0         # the schedule search's omega range
  omega_max: 500.0
  n_packings: 8
  # the recipe whose objective is the score: the interval just played is observed (the net
  # contact force on the intruder, the interval's progress and drive work, t/T, the previous
  # action, the schedule played), and the reward is Dinkelbach's F0 dx - lambda E per step with
  # lambda = the robust schedule's ratio on the training packings (0.374, its search's best)
  observe_interval: true
  observation_horizon: 250
  reward_mode: dinkelbach
  dinkelbach_ratio: 0.374
