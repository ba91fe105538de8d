# Basal-rule study, one rule per body kind: the grains under `stop` (the paper's sentence, applied
# to grains) and the intruder under `coulomb_before_drive` or `coulomb` (the paper's Table II gives
# the intruder-bottom contact a dynamic coefficient only). PAPER'S BOX, F0 = 0.8 N, omega = 20
# rad/s, from rest, at the Table III packing fractions on both sides of 0.806; 3 packings each,
# the same packings as bd_contrast (prepared under coulomb), so every run pairs with one there.
# TIME-CAPPED at 1 s of physical time; each run keeps its final state, so that
# `undulate sweep ... --time-cap 10 --extend` continues it instead of starting again.
name: basal_pair_contrast
preset: paper
policies: [sinusoid]
sample_every: 625             # 2 ms: the intruder series (bursts)
contact_every: 15625          # 50 ms: contacts, drag and Z (the observables cost ~a kernel step each)
control_steps: 625
workers: 1
basal_rules: [stop]
intruder_basal_rules: [coulomb_before_drive, coulomb]
packing_basal_rule: coulomb   # the packings of bd_contrast, bit for bit
seeds: [0, 1, 2]
packing_fractions: [0.76, 0.80, 0.806, 0.807, 0.81]
F0: [0.8]
omegas: [20]
time_cap: 1.0
jam: {window: 1.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}
