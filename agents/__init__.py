"""agents: the jobs run on top of dem_core and undulate_env, in three parts.

``common``
    Helpers both jobs use: command-line arguments, output-file checks, the figure helper.
``sweeps``
    The paper's sweeps: fixed open-loop policies, one run, a sweep of runs, their metrics and
    figures, the reproduction report, the demo and the basal-rule study.
``rl``
    Reinforcement learning on GranularIntruder-v1: PPO training and evaluation, the PPO study and
    report, the leaderboard of tuned open-loop schedules (which runs on the sweep engine).

``cli`` is the ``undulate`` command. A part imports only from the parts above it.
"""

#: The parts, in their order of dependence (``tests/test_layering.py`` checks it).
PARTS = ("common", "sweeps", "rl")
