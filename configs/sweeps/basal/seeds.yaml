# Basal-rule study: can the dense packing's stored force kick the creeping intruder out? Under the
# paper's rule at phi = 0.807 and F0 = 0.8 N the seed-0 intruder came within 5% of v' (its creep
# is pushed above the free 4.3e-4 m/s by the medium); other packings (seeds 1-4), PAPER'S BOX,
# omega = 1000 rad/s (the most loaded case of seed 0). TIME-CAPPED at 0.3 s.
name: basal_seeds
preset: paper
seeds: [1, 2, 3, 4]
policies: [sinusoid]
sample_every: 625
contact_every: 3125
control_steps: 625
workers: 2
packing_fractions: [0.807]
F0: [0.8]
omegas: [1000]
basal_rules: [stop]
time_cap: 0.3
jam: {window: 0.3, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
