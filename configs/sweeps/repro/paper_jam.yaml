# Reproduction, PAPER PRESET, phi = 0.807, F0 = 0.8 N: the threshold in omega, a constant
# force that jams, and the paper's "after jam" protocol (constant force until the jam, then the
# oscillation). TIME-CAPPED at 0.4 s of physical time.
name: repro_paper_jam
preset: paper
packing_fractions: [0.807]
omegas: [20, 125]
F0: [0.8]
seeds: [0]
policies: [constant, sinusoid, after_jam]
time_cap: 0.4
sample_every: 125
contact_every: 375
control_steps: 625
jam:
  window: 0.1                 # s: a jam is declared when x advanced < 20 um in 0.1 s
  min_progress: 2.0e-5
workers: 1
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
