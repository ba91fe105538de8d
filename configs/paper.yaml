# The paper's system: Carvalho & Franklin, PRE 2026, Tables I-III (SI units throughout).
# Exponent floats are written with a decimal point and a signed exponent (1.96e+9, 3.2e-6):
# PyYAML (YAML 1.1) parses e.g. "1.96e9" as a string.
name: paper

# Table I: properties of materials.
materials:
  steel:          # intruder; E already 100x smaller than real steel (1.96e11 Pa), as in the paper
    youngs_modulus: 1.96e+9
    poisson_ratio: 0.29
    density: 7800.0
  polyurethane:   # grains (PSM-4)
    youngs_modulus: 4.14e+6
    poisson_ratio: 0.5
    density: 1280.0
  glass:          # lateral walls and bottom plane
    youngs_modulus: 0.64e+11
    poisson_ratio: 0.23
    density: 2500.0

# Table I / Sec. III: intruder d_int = 16 mm, h_int = 3.6 mm; x_i = -160 mm, y_i = 0, x_f = 160 mm.
intruder:
  material: steel
  diameter: 0.016
  height: 0.0036
  start: [-0.160, 0.0]
  target_x: 0.160

# Table I / Sec. III: d_s = 4 mm, d_l = 5 mm, h_g = 3.2 mm.
grains:
  material: polyurethane
  height: 0.0032
  species:
    small:
      diameter: 0.004
    large:
      diameter: 0.005

# Table I: L_x x L_y = 400 mm x 400 mm, glass walls.
box:
  length_x: 0.4
  length_y: 0.4
  wall_material: glass

# Table II: restitution and (dynamic) friction coefficients.
contacts:
  grain_grain:      # epsilon_gg, mu_gg
    restitution: 0.3
    friction: 1.2
  grain_intruder:   # epsilon_gi, mu_gi
    restitution: 0.7
    friction: 1.8
  grain_wall:       # epsilon_gw, mu_gw
    restitution: 0.7
    friction: 0.4
  intruder_wall:    # NOT given by the paper; we reuse the grain-wall values
    restitution: 0.7
    friction: 0.4

# Table II: basal (bottom-wall) Coulomb friction and threshold velocity v'.
basal_friction:
  grain:
    static: 0.7     # mu_s,gw (grain-bottom wall)
    dynamic: 0.4    # the paper's "grain-walls" dynamic value mu_gw; the base is a glass wall
  intruder:
    static: 0.7     # paper gives only the dynamic 0.7 (mu_iw); static taken equal
    dynamic: 0.7    # mu_iw (intruder-bottom wall)
  speed_threshold: 5.0e-4   # v' = 5 x 10^-4 m/s
  gravity: 9.81
  spin_torque: false        # optional basal torque; not in the paper

# Eq. (3): F = |F0 cos(omega t)| i + F0 sin(omega t) j.
drive:
  F0: 0.8
  omega: 100.0

# Sec. III: Delta t = 3.2 x 10^-6 s.
time_step: 3.2e-6

# Table III: packing fraction -> numbers of small (N_s) and large (N_l) disks.
packings:
  0.76:  {small: 4832, large: 3092}
  0.79:  {small: 5023, large: 3215}
  0.80:  {small: 5087, large: 3256}
  0.805: {small: 5118, large: 3276}
  0.806: {small: 5125, large: 3280}
  0.807: {small: 5131, large: 3284}
  0.81:  {small: 5150, large: 3296}
packing_fraction: 0.807

numerics:
  neighbor_skin: 5.0e-4
  max_overlap_ratio: 0.4
