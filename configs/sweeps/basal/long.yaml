# Basal-rule study: a long creep into the dense packing under the paper's rule, PAPER'S BOX,
# phi = 0.807, F0 = 0.8 N, omega = 125 rad/s: does it slow as its front loads, does it break out?
# TIME-CAPPED at 10 s (3.1 million steps of 8415 bodies, ~30-40 min on one core).
name: basal_long
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.807]
F0: [0.8]
omegas: [125]
basal_rules: [stop]
time_cap: 10.0
jam: {window: 2.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
