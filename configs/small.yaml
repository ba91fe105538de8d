# Reduced domain (RL-sized preset), NOT the paper's configuration: a 120 mm x 80 mm box.
# Same materials, grains, contacts, basal friction, drive and time step as configs/paper.yaml;
# start and target x scaled to the box. Counts keep N_l/N_s ~= 3284/5131 (the paper's ratio,
# N_l = floor or ceil of N_s * 3284/5131) with integers chosen so that the implied packing
# fraction (sum N pi (d/2)^2 + pi (d_int/2)^2) / (Lx Ly), intruder included, is closest to the key.
name: small

materials:
  steel:          # paper Table I (E already 100x reduced by the paper)
    youngs_modulus: 1.96e+9
    poisson_ratio: 0.29
    density: 7800.0
  polyurethane:   # paper Table I
    youngs_modulus: 4.14e+6
    poisson_ratio: 0.5
    density: 1280.0
  glass:          # paper Table I
    youngs_modulus: 0.64e+11
    poisson_ratio: 0.23
    density: 2500.0

intruder:
  material: steel
  diameter: 0.016
  height: 0.0036
  start: [-0.040, 0.0]
  target_x: 0.040

grains:
  material: polyurethane
  height: 0.0032
  species:
    small:
      diameter: 0.004
    large:
      diameter: 0.005

box:
  length_x: 0.12
  length_y: 0.08
  wall_material: glass

# paper Table II
contacts:
  grain_grain:
    restitution: 0.3
    friction: 1.2
  grain_intruder:
    restitution: 0.7
    friction: 1.8
  grain_wall:
    restitution: 0.7
    friction: 0.4
  intruder_wall:    # NOT given by the paper; we reuse the grain-wall values
    restitution: 0.7
    friction: 0.4

basal_friction:
  grain:
    static: 0.7
    dynamic: 0.4    # the paper's "grain-walls" dynamic value; the base is a glass wall
  intruder:
    static: 0.7     # paper gives only the dynamic 0.7; static taken equal
    dynamic: 0.7
  speed_threshold: 5.0e-4
  gravity: 9.81
  spin_torque: false

drive:
  F0: 0.8
  omega: 100.0

time_step: 3.2e-6

packings:
  0.76:  {small: 282, large: 181}   # implied 0.76028, N_l/N_s 0.6418
  0.79:  {small: 294, large: 188}   # implied 0.79031, N_l/N_s 0.6395
  0.80:  {small: 298, large: 190}   # implied 0.79963, N_l/N_s 0.6376
  0.805: {small: 299, large: 192}   # implied 0.80503, N_l/N_s 0.6421
  0.807: {small: 301, large: 192}   # implied 0.80765, N_l/N_s 0.6379
  0.81:  {small: 301, large: 193}   # implied 0.80970, N_l/N_s 0.6412
  0.82:  {small: 306, large: 195}   # implied 0.82033, N_l/N_s 0.6373
# Default: the highest phi at which the intruder still makes clear progress under the paper's
# forcing (omega = 100 rad/s, phase 0), i.e. every seed advances >= 0.5 d_int in 0.5 s at both
# F0. Measured dx (mm) in 0.5 s, packing seeds 0/1/2/3 (`benchmarks/small_mobility.py`):
#   phi    F0 = 0.8 N                F0 = 1.5 N
#   0.76   x_f reached (80 mm) in 0.28 / 0.32 s   reached in 0.19 / 0.19 s
#   0.79   31.7 / 38.5               56.7 / 64.5
#   0.80   22.8 / 11.3 / 12.5 / 12.5 53.7 / 33.3 / 36.4 / 36.5
#   0.805  15.0 /  3.7 /  4.5 /  6.0 30.6 / 12.8 / 14.7 / 22.9
#   0.807   2.5 /  3.4 /  2.6 /  1.9 20.4 /  8.2 /  8.8 /  8.8
#   0.81    4.1 /  0.6               14.8 /  9.3
#   0.82    0.3 /  0.6                2.1 /  4.5
# The small box jams more easily than the paper's: its 0.807 barely moves at 0.8 N.
packing_fraction: 0.80

numerics:
  neighbor_skin: 5.0e-4
  max_overlap_ratio: 0.4
