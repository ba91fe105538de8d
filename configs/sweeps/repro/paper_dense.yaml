# Reproduction, PAPER PRESET at the densest Table III packing, phi = 0.81 (8447 bodies),
# F0 = 0.8 N: does a constant force jam here, and does the oscillation help, if it does not jam
# at 0.807 in our model? TIME-CAPPED at 0.4 s of physical time.
name: repro_paper_dense
preset: paper
packing_fractions: [0.81]
omegas: [20, 125]
F0: [0.8]
seeds: [0]
policies: [constant, sinusoid]
time_cap: 0.4
sample_every: 125
contact_every: 375
control_steps: 625
jam:
  window: 0.1
  min_progress: 2.0e-5
workers: 1
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
