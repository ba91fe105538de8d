# Reproduction, REDUCED DOMAIN: the `small` preset (0.12 m x 0.08 m box, ~460-500
# bodies, intruder from x = -40 mm to x_f = +40 mm), NOT the paper's 0.4 m x 0.4 m system, over
# every packing fraction of configs/small.yaml, the paper's omega range and both forces.
# TIME-CAPPED at 0.5 s of physical time (156,250 steps); runs that reach x_f end earlier.
# Measured: ~8-12 s wall per run on one core; 154 runs.
name: repro_small_grid
preset: small
packing_fractions: [0.76, 0.79, 0.80, 0.805, 0.807, 0.81, 0.82]
omegas: [1, 5, 10, 20, 50, 100, 125, 150, 250, 500, 1000]
F0: [0.8, 1.5]
seeds: [0]
policies: [sinusoid]
time_cap: 0.5
sample_every: 125
contact_every: 375
control_steps: 625
jam:
  window: 0.2
  min_progress: 2.0e-5
workers: 1
