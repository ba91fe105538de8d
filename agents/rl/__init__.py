"""The reinforcement-learning pipeline on GranularIntruder-v1: PPO training and evaluation, the
PPO study and its report, and the leaderboard of tuned open-loop schedules.
"""
