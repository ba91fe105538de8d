# Basal-rule study (docs/reproduction.md, "The basal rule"): the PAPER'S BOX, the paper's rule as
# written (basal_friction.rule: stop), packings prepared under the same rule. phi x F0 x omega.
# TIME-CAPPED at 1 s of physical time (312,500 steps of 7925-8447 bodies, ~150-250 s wall each).
# A creep of ~1e-4 m/s needs a jam test finer than the default: 10 um in 1 s.
name: basal_grid_stop
preset: paper
seeds: [0]
policies: [sinusoid]
sample_every: 625             # 2 ms
contact_every: 3125           # 10 ms: the contact observables cost ~as much as the kernel
control_steps: 625
workers: 2
packing_fractions: [0.76, 0.807, 0.80, 0.806, 0.81]
F0: [0.8, 1.5]
omegas: [10, 125, 1000]
basal_rules: [stop]
time_cap: 1.0
jam: {window: 1.0, min_progress: 1.0e-5}
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
