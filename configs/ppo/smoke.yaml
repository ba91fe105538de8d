# Tiny config for the smoke test (tests/test_train.py): a few hundred steps, short episodes.
seed: 0
n_envs: 2
n_timesteps: 256
policy: MlpPolicy
normalize: {norm_obs: true, norm_reward: true}
checkpoint_freq: 128
hyperparameters:
  n_steps: 64
  batch_size: 64
  n_epochs: 2
  learning_rate: 3.0e-4
  gamma: 0.99
policy_kwargs:
  net_arch: [16, 16]
env_kwargs:
  action_mode: angle
  n_packings: 2
  max_episode_steps: 20
