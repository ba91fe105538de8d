"""What a simulation is made of: the shipped presets, the time-step check, the validated
configuration (:func:`.config.load_config`) and the bodies and contact tables built from it
(:func:`.system.system_from_config`).
"""
