# Reproduction, PAPER PRESET at low packing fraction: phi = 0.76 (7925 bodies),
# F0 = 0.8 N (the paper's Figs. 3(a, c) and 7(d) case at omega = 20). TIME-CAPPED at 0.4 s of physical
# time: the paper's low-phi transits last ~10^3 s, so these runs measure the early-time <V> only.
name: repro_paper_low
preset: paper
packing_fractions: [0.76]
omegas: [10, 20, 125, 1000]
F0: [0.8]
seeds: [0]
policies: [sinusoid]
time_cap: 0.4
sample_every: 125
contact_every: 375
control_steps: 625
jam:
  window: 0.2
  min_progress: 2.0e-5
workers: 1
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
