# Basal-rule study: the preparation. The paper's rule (stop) run on packings prepared under the
# Coulomb hold (which keep the stresses static friction can hold), PAPER'S BOX, F0 = 0.8 N,
# omega = 125 rad/s. TIME-CAPPED at 1 s.
name: basal_prep_coulomb
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.76, 0.807]
F0: [0.8, 1.5]
omegas: [125]
basal_rules: [stop]
packing_basal_rule: coulomb
time_cap: 1.0
jam: {window: 1.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
