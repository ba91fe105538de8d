# Basal-rule study: the initial state. The intruder launched at 0.01 m/s (above v' = 5e-4 m/s)
# instead of released from rest, under the paper's rule, PAPER'S BOX, F0 = 0.8 N, omega = 125
# rad/s. TIME-CAPPED at 0.5 s.
name: basal_launched
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.76, 0.807]
F0: [0.8]
omegas: [125]
basal_rules: [stop]
initial_speed: 0.01
time_cap: 0.5
jam: {window: 0.5, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
