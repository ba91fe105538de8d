"""Helpers shared by the sweeps and the RL pipeline: command-line arguments, output-file checks,
the matplotlib figure helper.
"""
