# Reproduction, PAPER PRESET, complete transits: phi = 0.807, F0 = 0.8 N, the paper's
# box and counts. Capped at 2 s of physical time, which every run is expected to need less than
# (in the 0.4 s runs of paper_jam.yaml the intruder advanced ~0.3 m/s at omega = 20), so the
# results are the paper's observables: Delta S and Delta t to x_f = +160 mm (or a jam).
name: repro_paper_transit
preset: paper
packing_fractions: [0.807]
omegas: [1, 10, 100, 1000]
F0: [0.8]
seeds: [0]
policies: [sinusoid]
time_cap: 2.0
sample_every: 125
contact_every: 375
control_steps: 625
jam:
  window: 0.2
  min_progress: 2.0e-5
workers: 1
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
