"""agents: baseline policies, sweeps, training and plotting on top of dem_core and undulate_env."""
