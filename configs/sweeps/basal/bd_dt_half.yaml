# Basal-rule study, coulomb_before_drive at dt/2 = 1.6e-6 s on the packings of bd_contrast.yaml
# (prepared at the paper's dt), PAPER'S BOX, phi = 0.76 and 0.807, F0 = 0.8 N, omega = 20 rad/s,
# seed 0. TIME-CAPPED at 0.5 s (312,500 steps at dt/2).
name: basal_bd_dt_half
preset: paper
policies: [sinusoid]
sample_every: 1250            # 2 ms at dt/2
contact_every: 31250          # 50 ms
control_steps: 1250
workers: 1
basal_rules: [coulomb_before_drive]
packing_basal_rule: coulomb   # the same packings, bit for bit (no drive acts in a preparation)
seeds: [0]
packing_fractions: [0.76, 0.807]
F0: [0.8]
omegas: [20]
time_cap: 0.5
jam: {window: 0.5, min_progress: 1.0e-5}
overrides: {time_step: 1.6e-6}
packing_time_step: 3.2e-6
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
