# Basal-rule study: the force at which the intruder leaves the creep under the paper's rule, in the
# PAPER'S BOX at phi = 0.76, omega = 125 rad/s. In free space it breaks loose above
# F0 = m_int v'/dt = 0.88 N (released from rest). TIME-CAPPED at 0.5 s.
name: basal_threshold
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.76]
F0: [0.85, 0.9, 0.95, 1.0, 1.2]
omegas: [125]
basal_rules: [stop]
time_cap: 0.5
jam: {window: 0.5, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
