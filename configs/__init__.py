"""The bundled configuration files, installed as the package ``undulate_configs``.

Presets (``*.yaml``), sweeps (``sweeps/``) and PPO training configs (``ppo/``); look them up by
name with :mod:`dem_core.configuration.presets` (``undulate presets`` lists them).
"""
