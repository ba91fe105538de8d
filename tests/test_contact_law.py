"""Herman's disk contact law, damping, Coulomb cap, and the conservation laws of the pair forces.

Reference values come from docs/model.md §2.2 (sanity figures) and formulas re-derived here, never
from the code under test compared with itself: the stiffness is checked against those figures,
the closed-form elastic energy against numerical quadrature of k_n(s) s, the forces against the
formulas written out by hand, and the kernel's force loop against momentum and angular momentum
conservation of a free cluster.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import dem_core as dc
from dem_core.configuration.system import GRAIN, INTRUDER, system_from_config
from dem_core.physics.contact import (
    contact_force,
    damping_beta,
    effective_modulus,
    effective_shear_modulus,
    herman_f,
    normal_elastic_energy,
    normal_stiffness,
)

# Paper Table I: polyurethane grains, d = 4 and 5 mm, h = 3.2 mm.
E_PU, NU_PU = 4.14e6, 0.5
H_G = 3.2e-3
R_SMALL, R_LARGE = 2.0e-3, 2.5e-3
E_C = E_PU / (2.0 * (1.0 - NU_PU**2))  # two equal bodies: 1/E_c = 2 (1 - nu^2) / E
DT = 3.2e-6


def approx(expected, rel=1e-12, abs=0.0):
    """pytest.approx with abs = 0 by default: its default abs = 1e-12 would silently accept any
    energy (~1e-15 J at delta = 1e-9 m) or spring elongation (~1e-8 m) checked here."""
    return pytest.approx(expected, rel=rel, abs=abs)


def f_ref(x: float) -> float:
    """Herman's fit written out from docs/model.md §2 (independent of dem_core.physics.contact)."""
    return (0.9117 * x * x + 0.2722 * x + 0.003324) / (x * x + 1.524 * x + 0.03159)


def k_n_ref(delta: float, r_c: float, h_m: float, E_c: float) -> float:
    return math.pi * E_c * h_m * f_ref(delta * r_c / (2.0 * h_m * h_m))


# ------------------------------------------------------------------------------------------------
# Stiffness and moduli
# ------------------------------------------------------------------------------------------------


def test_herman_f_at_zero():
    # f(0) = 0.003324 / 0.03159 = 0.1052232; docs/model.md §2.2 quotes 0.105223.
    assert herman_f(0.0) == approx(0.105223, abs=1e-6)


def test_effective_moduli_of_polyurethane_pair():
    E_c = effective_modulus(E_PU, NU_PU, E_PU, NU_PU)
    G_c = effective_shear_modulus(E_PU, NU_PU, E_PU, NU_PU)
    assert E_c == approx(E_PU / 1.5, rel=1e-14)  # 1/E_c = 2 * 0.75 / E
    # 1/G_c = 2 * [2 (2 - 0.5)(1 + 0.5)] / E = 9 / E, so G_c / E_c = 1.5 / 9 = 1/6 exactly.
    assert G_c / E_c == approx(1.0 / 6.0, rel=1e-14)


def test_grain_grain_stiffness_at_first_touch():
    # k_n(0) = pi E_c h_m f(0) does not depend on r_c: 2919.56 N/m; model.md §2.2 quotes 2920. The
    # 0.5 N/m window is the rounding of the quoted figure.
    for r_c in (R_SMALL / 2.0, R_SMALL * R_LARGE / (R_SMALL + R_LARGE), R_LARGE / 2.0):
        assert normal_stiffness(0.0, r_c, H_G, E_C) == approx(2920.0, abs=0.5)
        # delta -> 0 is continuous (no jump at first touch)
        assert normal_stiffness(1e-12, r_c, H_G, E_C) == approx(2920.0, abs=0.5)


def test_small_large_pair_stiffness_at_53_7_um():
    r_c = R_SMALL * R_LARGE / (R_SMALL + R_LARGE)
    # model.md's figure (§2.2), quoted to 1 N/m.
    assert normal_stiffness(53.7e-6, r_c, H_G, E_C) == approx(3176.0, abs=1.0)
    assert normal_stiffness(53.7e-6, r_c, H_G, E_C) == approx(
        k_n_ref(53.7e-6, r_c, H_G, E_C), rel=1e-14
    )


def test_contact_table_from_paper_config():
    """The tables the kernel reads hold the hand-computed E_c and G_c/E_c = 1/6."""
    cfg = dc.load_config("paper")
    sim = dc.two_disks(cfg)
    c = sim.system.contacts
    assert c.pair_Ec[GRAIN, GRAIN] == approx(E_C, rel=1e-13)
    assert c.pair_g[GRAIN, GRAIN] == approx(1.0 / 6.0, rel=1e-13)
    assert c.pair_beta[GRAIN, GRAIN] == approx(
        math.log(0.3) / math.sqrt(math.log(0.3) ** 2 + math.pi**2), rel=1e-14
    )
    assert c.pair_mu[GRAIN, GRAIN] == 1.2
    assert c.pair_mu[GRAIN, INTRUDER] == 1.8 and c.wall_mu[GRAIN] == 0.4


def test_tangential_stiffness_equals_normal_for_grain_grain():
    """k_t = 6 (G_c/E_c) k_n = k_n for nu = 0.5, read back from the kernel's stick branch.

    With u_t = 0 the stick force is -k_t xi exactly (no damping), so -F_t / xi is the k_t the
    kernel used; compare it with the independently computed k_n.
    """
    g = effective_shear_modulus(E_PU, NU_PU, E_PU, NU_PU) / E_C
    for delta in (1e-7, 2e-5, 2e-4):
        xi = 1e-9  # tiny: far inside the Coulomb cone
        out = contact_force(delta, 0.0, 0.0, xi, 1e-3, H_G, 2.5e-5, E_C, g, -0.3, 1.2, DT)
        assert not out[6]  # stick
        k_t = -out[1] / xi
        assert k_t == approx(k_n_ref(delta, 1e-3, H_G, E_C), rel=1e-12)


# ------------------------------------------------------------------------------------------------
# Elastic energy
# ------------------------------------------------------------------------------------------------

GEOMETRIES = [
    (R_SMALL / 2.0, H_G, E_C),  # small-small grains
    (R_SMALL * R_LARGE / (R_SMALL + R_LARGE), H_G, E_C),  # small-large
    (8e-3 * R_SMALL / (8e-3 + R_SMALL), H_G, 1.0 / (0.75 / E_PU + (1 - 0.29**2) / 1.96e9)),
]


def _quad_energy(delta: float, r_c: float, h_m: float, E_c: float) -> float:
    ref, err = quad(lambda s: k_n_ref(s, r_c, h_m, E_c) * s, 0.0, delta, epsabs=0.0, epsrel=1e-13)
    assert err <= 1e-12 * ref
    return ref


@pytest.mark.parametrize("geom", GEOMETRIES)
@pytest.mark.parametrize("delta", [1e-6, 5e-6, 5.37e-5, 2e-4, 5e-4])
def test_normal_energy_matches_quadrature(geom, delta):
    """U(delta) = int_0^delta k_n(s) s ds: closed form vs adaptive quadrature, rel 1e-9.

    0.5 mm is 25 % of a small radius (x ~ 0.02), far beyond any physical overlap; 1 um is below
    the typical overlap of a packing (~10 um). Tiny overlaps: see the next test.
    """
    r_c, h_m, E_c = geom
    ref = _quad_energy(delta, r_c, h_m, E_c)
    assert normal_elastic_energy(delta, r_c, h_m, E_c) == approx(ref, rel=1e-9)


@pytest.mark.parametrize("geom", GEOMETRIES[:2])
@pytest.mark.parametrize("delta", [1e-13, 1e-11, 1e-9, 1e-7])
def test_normal_energy_matches_quadrature_tiny_overlap(geom, delta):
    """Same check at tiny overlaps (x down to ~5e-12), where the closed form alone cancels O(x)
    terms and loses relative accuracy (2e-14 / x); the series branch must hold rel 1e-9."""
    r_c, h_m, E_c = geom
    ref = _quad_energy(delta, r_c, h_m, E_c)
    assert normal_elastic_energy(delta, r_c, h_m, E_c) == approx(ref, rel=1e-9)


def test_normal_energy_is_continuous_at_the_series_switch():
    """Series (x < 0.002) and closed form (x >= 0.002) agree where they meet."""
    from dem_core.physics.contact import _X_SERIES, herman_x_f_integral

    below = herman_x_f_integral(_X_SERIES * (1 - 1e-12))
    above = herman_x_f_integral(_X_SERIES)
    assert below == approx(above, rel=1e-10)


def test_normal_energy_tiny_overlap_absolute_error_is_negligible():
    """What does hold at tiny overlaps: U -> k_n(0) delta^2 / 2 with an absolute error far below
    any energy that matters in the ledger (a grain at v' = 5e-4 m/s carries 6e-12 J)."""
    r_c, h_m, E_c = GEOMETRIES[0]
    for delta in (1e-13, 1e-11, 1e-9):
        ref = _quad_energy(delta, r_c, h_m, E_c)
        got = normal_elastic_energy(delta, r_c, h_m, E_c)
        assert abs(got - ref) <= 1e-11 * delta  # J (round-off ~ 6e-13 delta); U ~ 1.5e3 delta^2
        assert got == approx(0.5 * k_n_ref(0.0, r_c, h_m, E_c) * delta**2, rel=1e-2)


@pytest.mark.parametrize("delta", [1e-6, 5e-6, 5.37e-5, 2e-4, 5e-4])
def test_normal_energy_derivative_is_the_force(delta):
    """dU/d delta = k_n(delta) delta (the force is conservative with this potential).

    Central difference with h = 1e-3 delta: truncation ~ (h/delta)^2 x (relative curvature of
    k_n, < 1 here) ~ 1e-6 at most, and the closed form's own round-off (<= 3e-10 relative at
    1 um, see above) is amplified by delta / h = 1e3; tolerance 1e-6.
    """
    r_c, h_m, E_c = GEOMETRIES[1]
    h = 1e-3 * delta
    dU = (
        normal_elastic_energy(delta + h, r_c, h_m, E_c)
        - normal_elastic_energy(delta - h, r_c, h_m, E_c)
    ) / (2.0 * h)
    assert dU == approx(k_n_ref(delta, r_c, h_m, E_c) * delta, rel=1e-6)


def test_normal_energy_zero_without_overlap():
    assert normal_elastic_energy(0.0, 1e-3, H_G, E_C) == 0.0
    assert normal_elastic_energy(-1e-6, 1e-3, H_G, E_C) == 0.0


# ------------------------------------------------------------------------------------------------
# contact_force: normal force, damping, Coulomb cap, history
# ------------------------------------------------------------------------------------------------

R_C = 1e-3
M_EFF = 2.57e-5  # half a small grain's mass
G_RATIO = 1.0 / 6.0
MU = 1.2
BETA = damping_beta(0.3)


def _gammas(delta: float) -> tuple[float, float, float, float]:
    k_n = k_n_ref(delta, R_C, H_G, E_C)
    k_t = 6.0 * G_RATIO * k_n
    gamma_n = -BETA * math.sqrt(5.0 * k_n * M_EFF)
    gamma_t = -2.0 * BETA * math.sqrt(5.0 * k_n * M_EFF) * math.sqrt(G_RATIO)
    return k_n, k_t, gamma_n, gamma_t


def test_damping_beta():
    for e in (0.3, 0.7):
        assert damping_beta(e) == approx(
            math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2), rel=1e-14
        )
    assert damping_beta(1.0) == 0.0


def test_normal_force_spring_plus_dashpot():
    delta, v_n = 3e-5, -0.04  # approaching: the dashpot adds to the repulsion
    k_n, _, gamma_n, _ = _gammas(delta)
    F_n, _, _, Fd_n, *_ = contact_force(
        delta, v_n, 0.0, 0.0, R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT
    )
    assert Fd_n == approx(-gamma_n * v_n, rel=1e-13) and Fd_n > 0.0
    assert F_n == approx(k_n * delta - gamma_n * v_n, rel=1e-13)


def test_normal_force_turns_attractive_when_separating():
    """No clipping (docs/model.md §2.3): near delta = 0 on the way out the dashpot wins, F_n < 0."""
    delta, v_n = 1e-8, +0.04
    k_n, _, gamma_n, _ = _gammas(delta)
    F_n = contact_force(delta, v_n, 0.0, 0.0, R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT)[0]
    assert F_n == approx(k_n * delta - gamma_n * v_n, rel=1e-12)
    assert F_n < 0.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_coulomb_cap_and_truncated_spring(sign):
    """Sliding: |F_t| = mu |F_n|, opposite to the spring's stretch; -k_t xi_new = F_t; no viscous
    term; slip work cap |xi_trial - xi_new|."""
    delta, v_n = 2e-5, -0.01
    u_t = sign * 0.3
    xi = sign * 5e-5  # k_t |xi| ~ 0.15 N vs mu F_n ~ 1.2 * 0.061 N = 0.073 N
    k_n, k_t, gamma_n, _ = _gammas(delta)
    F_n_ref = k_n * delta - gamma_n * v_n
    xi_trial = xi + u_t * DT
    assert k_t * abs(xi_trial) > MU * abs(F_n_ref)  # the case really is beyond the cone
    F_n, F_t, xi_new, _, Fd_t, d_slip, sliding = contact_force(
        delta, v_n, u_t, xi, R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT
    )
    assert sliding
    assert abs(F_t) == approx(MU * abs(F_n_ref), rel=1e-13)
    assert np.sign(F_t) == -sign  # opposes the stretch (and the sliding direction)
    assert -k_t * xi_new == approx(F_t, rel=1e-13)
    assert Fd_t == 0.0
    assert d_slip == approx(MU * abs(F_n_ref) * abs(xi_trial - xi_new), rel=1e-12)
    assert d_slip > 0.0


def test_stick_branch_accumulates_history():
    """Inside the cone: xi_new = xi + u_t dt exactly, F_t = -k_t xi_new - gamma_t u_t."""
    delta, v_n, u_t, xi = 4e-5, 0.0, 0.02, -3e-8
    k_n, k_t, _, gamma_t = _gammas(delta)
    F_n, F_t, xi_new, _, Fd_t, d_slip, sliding = contact_force(
        delta, v_n, u_t, xi, R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT
    )
    assert not sliding and d_slip == 0.0
    assert xi_new == xi + u_t * DT  # same IEEE operations, no fast-math: bit-identical
    assert Fd_t == approx(-gamma_t * u_t, rel=1e-13)
    assert F_t == approx(-k_t * xi_new - gamma_t * u_t, rel=1e-12)


def test_cone_boundary_is_sharp():
    """Spring force just below / just above mu F_n flips the branch (within 1e-9 relative)."""
    delta = 3e-5
    k_n, k_t, *_ = _gammas(delta)
    F_n = k_n * delta
    xi_cone = MU * F_n / k_t
    below = contact_force(
        delta, 0.0, 0.0, xi_cone * (1 - 1e-9), R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT
    )
    above = contact_force(
        delta, 0.0, 0.0, xi_cone * (1 + 1e-9), R_C, H_G, M_EFF, E_C, G_RATIO, BETA, MU, DT
    )
    assert not below[6] and above[6]
    assert above[2] == approx(xi_cone, rel=1e-12)  # truncated back onto the cone


# ------------------------------------------------------------------------------------------------
# Newton's third law and angular momentum through the full force loop
# ------------------------------------------------------------------------------------------------


def _cluster(seed: int = 7, n_grains: int = 30, max_overlap: float = 1.0e-4):
    """An intruder (r = 8 mm) with ~30 overlapping 4/5 mm grains grown around it.

    Each new grain is placed against a random existing body with an overlap in [0, 0.1 mm] and
    kept if it overlaps no body by more than 0.1 mm (5 % of a small radius): every grain has at
    least one contact, many have several.
    """
    rng = np.random.default_rng(seed)
    r, x, y = [8e-3], [0.0], [0.0]
    while len(r) < n_grains + 1:
        rn = float(rng.choice([R_SMALL, R_LARGE]))
        k = int(rng.integers(len(r)))
        ang = rng.uniform(0.0, 2.0 * np.pi)
        dist = r[k] + rn - rng.uniform(0.0, max_overlap)
        xn, yn = x[k] + dist * np.cos(ang), y[k] + dist * np.sin(ang)
        overlap = np.asarray(r) + rn - np.hypot(np.asarray(x) - xn, np.asarray(y) - yn)
        if overlap.max() <= max_overlap:
            r.append(rn)
            x.append(xn)
            y.append(yn)
    kind = np.full(len(r), GRAIN)
    kind[0] = INTRUDER
    return np.asarray(r), kind, np.asarray(x), np.asarray(y), rng


def _free_cluster_sim(seed: int = 7) -> dc.Simulation:
    """Cluster without walls and without basal friction, random velocities and large spins.

    gravity = 0 makes the basal forces vanish, but the hold rule still stops a body whose net
    force is exactly zero and whose speed is <= v' (see test_basal); speed_threshold = 0 removes
    that too, so the system is truly isolated.
    """
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    r, kind, x, y, rng = _cluster(seed)
    system = system_from_config(cfg, r, kind, walls=False)
    system.speed_threshold = 0.0
    n = r.size
    vx, vy = rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.05, n)
    w = rng.normal(0.0, 300.0, n)  # rim speeds ~0.6 m/s: many contacts reach the Coulomb cap
    vx[0] *= 0.1
    vy[0] *= 0.1
    w[0] *= 0.1
    return dc.Simulation(system, x, y, vx, vy, w)


def test_newton_third_law_in_the_force_loop():
    sim = _free_cluster_sim()
    b, st = sim.system.bodies, sim.state
    v0x, v0y = st.vx.copy(), st.vy.copy()
    sim.run(1)
    last = sim.last_contact_forces()
    assert sim.stats().contacts >= 25  # the cluster really is in contact
    # Sum of all contact forces vanishes to round-off (each pair adds +f to i and -f to j).
    scale = np.abs(last[0]).sum() + np.abs(last[1]).sum()
    assert abs(last[0].sum()) <= 1e-13 * scale
    assert abs(last[1].sum()) <= 1e-13 * scale
    # And so the total momentum change over the step: sum m dv = dt sum F = 0.
    dpx, dpy = b.mass * (st.vx - v0x), b.mass * (st.vy - v0y)
    dscale = np.abs(dpx).sum() + np.abs(dpy).sum()
    assert dscale > 0.0
    assert abs(dpx.sum()) <= 1e-12 * dscale and abs(dpy.sum()) <= 1e-12 * dscale


def test_pair_forces_are_exactly_opposite():
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    # centres 2e-5 m closer than touching, disk 2 shifted 1 mm sideways: oblique contact
    offset = 1e-3
    sep = math.sqrt((R_SMALL + 8e-3 - 2e-5) ** 2 - offset**2)
    sim = dc.two_disks(
        cfg, kinds=(GRAIN, INTRUDER), separation=sep, velocity_1=(0.1, 0.03), offset_y=offset
    )
    sim.state.omega[:] = (50.0, -5.0)
    sim.run(1)
    last = sim.last_contact_forces()
    assert last[0][0] == -last[0][1] and last[1][0] == -last[1][1]
    assert last[0][0] != 0.0 and last[1][0] != 0.0


def _angular_momentum(sim: dc.Simulation) -> tuple[float, float]:
    b, s = sim.system.bodies, sim.state
    terms = np.concatenate([b.mass * (s.x * s.vy - s.y * s.vx), b.inertia * s.omega])
    return float(terms.sum()), float(np.abs(terms).sum())


def test_torques_balance_the_moment_of_the_pair_forces():
    """Per step: sum_i (x_i f_y,i - y_i f_x,i) + sum_i tau_i = 0.

    For one pair the orbital moment of (+f on i, -f on j) is d F_t with d = |x_i - x_j|, and the
    spin torques are -(c_i + c_j) F_t. With the lever arms c = r - delta/2 (model.md §2.4),
    c_i + c_j = r_i + r_j - delta = d exactly, so the torques balance for every pair. (With c = r
    they would leave delta F_t per contact, ~ delta/d ~ 1e-2 of the orbital moment: 1e8 times the
    tolerance below.) This checks the contact loop directly, step by step, while contacts stick
    and slide.
    """
    sim = _free_cluster_sim()
    slid = 0
    for _ in range(60):
        st = sim.state
        x, y = st.x.copy(), st.y.copy()  # forces are evaluated at the pre-step positions
        sim.run(1)
        last = sim.last_contact_forces()
        orbital = x * last[1] - y * last[0]
        scale = np.abs(orbital).sum() + np.abs(last[2]).sum()
        assert abs(orbital.sum() + last[2].sum()) <= 1e-12 * scale
        slid = max(slid, sim.stats().sliding_contacts)
    assert slid > 0  # the Coulomb branch was exercised


def test_angular_momentum_conserved_over_hundreds_of_steps():
    """L = sum m (x v_y - y v_x) + I omega is conserved exactly by the scheme: with
    x_{n+1} = x_n + dt v_{n+1}, x_{n+1} x v_{n+1} = x_n x v_{n+1}, so L_{n+1} - L_n =
    dt (sum x_n x F_n + sum tau_n) = 0 by the torque balance above. Only round-off remains
    (~1e-15 per step relative to sum |terms|); 1e-10 leaves room over 300 steps.
    """
    sim = _free_cluster_sim()
    b, st = sim.system.bodies, sim.state
    L0, scale = _angular_momentum(sim)
    p0 = np.array([np.dot(b.mass, st.vx), np.dot(b.mass, st.vy)])
    pscale = np.dot(b.mass, np.hypot(st.vx, st.vy))
    max_contacts = 0
    for _ in range(30):
        sim.run(10)
        max_contacts = max(max_contacts, sim.stats().contacts)
        L, _ = _angular_momentum(sim)
        assert abs(L - L0) <= 1e-10 * scale
        p = np.array([np.dot(b.mass, st.vx), np.dot(b.mass, st.vy)])
        assert np.all(np.abs(p - p0) <= 1e-12 * pscale)
    assert max_contacts >= 25
    # the spins really changed (torques acted): the test is not trivially satisfied
    assert np.max(np.abs(st.omega - _free_cluster_sim().state.omega)) > 1.0
