# Quick sweep (`make demo`): a few minutes on 2 cores.
# REDUCED DOMAIN: the `small` preset (0.12 m x 0.08 m box, ~500 grains, start -40 mm, target
# x_f = +40 mm), NOT the paper's 0.4 m x 0.4 m system. Every run is also TIME-CAPPED at 0.3 s of
# physical time (93,750 steps), far shorter than the paper's transits: most runs end by the cap,
# and every output file, the summary and the figures say so.
# Measured: ~5-6 s wall per run (494 bodies at ~8-9e6 particle-steps/s per core, observables
# included), 16 runs on 2 workers.
name: quick
preset: small
packing_fractions: [0.76, 0.807]   # keys of configs/small.yaml's packings table
omegas: [5, 10, 25, 50, 125, 250, 500, 1000]   # rad/s
F0: [0.8]                           # N
seeds: [0]
policies: [sinusoid]                # the paper's Eq. 3 forcing
time_cap: 0.3                       # s of physical time per run
sample_every: 125                   # intruder series every 0.4 ms
contact_every: 375                  # contact observables every 1.2 ms (the paper's interval)
control_steps: 625                  # policy called every 2 ms
jam:
  window: 0.1                       # s: jammed if x has not advanced by min_progress in this time
  min_progress: 1.0e-5              # m
workers: 2
