# Basal-rule study: the time-step dependence, PAPER'S BOX at phi = 0.76, F0 = 0.8 N, omega = 125
# rad/s, all three rules at the paper's dt = 3.2e-6 s (compare dt_half.yaml: the same packings at
# dt/2). TIME-CAPPED at 0.5 s. Packings prepared at the paper's dt under the run's rule.
name: basal_dt_full
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.76]
F0: [0.8]
omegas: [125]
basal_rules: [stop, stop_end_of_step, coulomb]
time_cap: 0.5
jam: {window: 0.5, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
