# Basal-rule study, coulomb_before_drive: the third packing of bd_omega's point phi = 0.807,
# omega = 1 rad/s (bd_omega was stopped before it ran), PAPER'S BOX, F0 = 0.8 N, from rest.
# TIME-CAPPED at 1 s. Its row joins the point's other two packings in the point table.
name: basal_bd_omega_one
preset: paper
policies: [sinusoid]
sample_every: 625             # 2 ms: the intruder series (bursts, the paper's Fig. 3)
contact_every: 15625          # 50 ms: contacts, drag and Z (the observables cost ~a kernel step each)
control_steps: 625
workers: 1
basal_rules: [coulomb_before_drive]
packing_basal_rule: coulomb   # the same packings, bit for bit (no drive acts in a preparation)
seeds: [2]
packing_fractions: [0.807]
F0: [0.8]
omegas: [1]
time_cap: 1.0
jam: {window: 1.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
