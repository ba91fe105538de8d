# Reproduction, PAPER PRESET at high packing fraction: the paper's 0.4 m x 0.4 m box,
# 8416 bodies at phi = 0.807, F0 = 1.5 N (the paper's Figs. 4(c) and 7(a-c) case), omega across
# the peak.
# TIME-CAPPED at 0.4 s of physical time (125,000 steps), far shorter than a full transit at low
# omega: <V> is Delta S / Delta t over the capped window, and every output says so.
# Measured: ~90-110 s wall per run on one core.
name: repro_paper_high
preset: paper
packing_fractions: [0.807]
omegas: [10, 50, 100, 125, 150, 250, 1000]
F0: [1.5]
seeds: [0]
policies: [sinusoid]
time_cap: 0.4
sample_every: 125
contact_every: 375            # the paper's interval (0.0012 s)
control_steps: 625
jam:
  window: 0.2                 # s
  min_progress: 2.0e-5        # m: < 0.1 mm/s over 0.2 s counts as jammed
workers: 1
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
