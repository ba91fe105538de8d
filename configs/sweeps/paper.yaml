# The paper's sweep (Carvalho & Franklin, PRE 113, 055422 (2026), Figs. 2, 6, 9): every Table III
# packing fraction, omega from 1 to 1000 rad/s, F0 = 0.8 and 1.5 N, on the `paper` preset
# (0.4 m x 0.4 m box, intruder from x = -160 mm to x_f = +160 mm, 7925-8447 bodies).
#
# TIME CAP: 10 s of physical time per run (3,125,000 steps). The paper's high-phi transits
# (phi > 0.806) take ~0.1-30 s and mostly fit; its low-phi runs (<V> ~ 1.5-3e-4 m/s over 0.32 m)
# take ~1000-2000 s and do NOT: those runs end by the cap, are labelled `time_capped` in their
# files and in the summary, and their <V> is the capped estimate Delta S / 10 s.
#
# COST ESTIMATE at our measured single-thread throughput, 9e6 particle-steps/s on the paper system
# (8416 bodies, phi = 0.807): 9e6 / 8416 = 1,069 steps/s, and 1 s of physical time is
# 1 / 3.2e-6 = 312,500 steps, i.e. 292 s of wall time per physical second.
#   per point, at most (capped):   3.125e6 steps  x 8416 bodies / 9e6 = 2,920 s = 0.81 h
#   grid: 7 phi x 16 omegas x 2 F0 x 1 seed = 224 points
#   whole sweep, upper bound:      224 x 0.81 h = 182 core-hours = ~91 h on 2 cores
#   (runs that reach x_f or jam earlier cost less.)
# Re-measured after the integrator speed-ups (commit a402df6, one thread, phi = 0.807, this
# sweep's sampling and contact observables included: 1.35e7 particle-steps/s, observables cost
# < 1 %): 0.54 h per capped point, <= 121 core-hours (~61 h on 2 cores) for the whole grid.
# Without the cap the 128 low-phi points alone need ~1e8-3e8 steps each (~26-80 h per point,
# ~3,000-10,000 core-hours in all): use a cluster (`undulate sweep ... --scheduler ADDRESS`).
# The first use of each (phi, seed) also prepares its packing (~20 s measured at phi = 0.807;
# cached afterwards).
name: paper
preset: paper
packing_fractions: [0.76, 0.79, 0.80, 0.805, 0.806, 0.807, 0.81]   # Table III
omegas: [1, 2.5, 5, 10, 20, 50, 75, 100, 125, 150, 200, 250, 300, 500, 750, 1000]   # rad/s
F0: [0.8, 1.5]                      # N
seeds: [0]
policies: [sinusoid]                # Eq. 3; add after_jam for the paper's "after jam" cases
time_cap: 10.0                      # s of physical time per run
sample_every: 125                   # intruder series every 0.4 ms
contact_every: 375                  # contact observables every 1.2 ms (the paper's interval)
control_steps: 625
jam:
  window: 2.0                       # s: jammed if x has not advanced by min_progress in this time
  min_progress: 1.0e-4              # m (0.1 mm: 5e-5 m/s, below the paper's slowest <V>)
workers: 2
checkpoint: {every: 0.1, minutes: 10, final: true}   # resumable mid-run; --extend continues to a longer cap
