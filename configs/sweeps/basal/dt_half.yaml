# Basal-rule study: the time-step dependence, PAPER'S BOX at phi = 0.76, F0 = 0.8 N, omega = 125
# rad/s, all three rules at dt/2 = 1.6e-6 s, on the packings of dt_full.yaml (prepared at
# the paper's dt). TIME-CAPPED at 0.5 s. Packings prepared at the paper's dt under the run's rule.
name: basal_dt_half
preset: paper
seeds: [0]
policies: [sinusoid]
workers: 2
packing_fractions: [0.76]
F0: [0.8]
omegas: [125]
basal_rules: [stop, stop_end_of_step, coulomb]
time_cap: 0.5
jam: {window: 0.5, min_progress: 1.0e-5}
overrides: {time_step: 1.6e-6}
packing_time_step: 3.2e-6
sample_every: 1250
contact_every: 6250
control_steps: 1250
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
