# Basal-rule study, coulomb_before_drive: <V>(omega) on the slow side of the contrast, PAPER'S BOX,
# phi = 0.76, F0 = 0.8 N, from rest; 3 packings each (bd_omega's phi = 0.76 half). TIME-CAPPED at 1 s.
name: basal_bd_omega_low
preset: paper
policies: [sinusoid]
sample_every: 625             # 2 ms: the intruder series (bursts, the paper's Fig. 3)
contact_every: 15625          # 50 ms: contacts, drag and Z (the observables cost ~a kernel step each)
control_steps: 625
workers: 1
basal_rules: [coulomb_before_drive]
packing_basal_rule: coulomb   # the same packings, bit for bit (no drive acts in a preparation)
seeds: [0, 1, 2]
packing_fractions: [0.76]
F0: [0.8]
omegas: [125, 1, 1000, 10]
time_cap: 1.0
jam: {window: 1.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
