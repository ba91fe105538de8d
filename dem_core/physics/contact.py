"""Herman's disk law, Hertz-Mindlin-style damping and tangential history (docs/model.md §2).

Two disks of radii r_i, r_j and heights h_i, h_j overlap by delta = r_i + r_j - |x_i - x_j|.
Herman's model for parallel cylinders of finite height gives a *secant* normal stiffness

    x   = delta r_c / (2 h_m^2),       r_c = r_i r_j / (r_i + r_j),  h_m = min(h_i, h_j)
    f(x) = (0.9117 x^2 + 0.2722 x + 0.003324) / (x^2 + 1.524 x + 0.03159)
    k_n = pi E_c h_m f(x),             F_n,elastic = k_n delta
    k_t = 6 (G_c / E_c) k_n

and restitution-based viscous damping as in LIGGGHTS' Hertz model,

    beta = ln e / sqrt(ln^2 e + pi^2),   gamma_n = -beta sqrt(5 k_n m*),
    gamma_t = -2 beta sqrt(5 k_n m*) sqrt(G_c / E_c).

For a wall, r_c = r_i, h_m = h_i and m* = m_i. The functions here are scalar Numba kernels, used by
the force loop and directly by tests.
"""

from __future__ import annotations

import math

import numpy as np

from ..support.jit import njit

# Coefficients of Herman's rational fit f(x) = (A x^2 + B x + C) / (x^2 + D x + E).
HERMAN_A = 0.9117
HERMAN_B = 0.2722
HERMAN_C = 0.003324
HERMAN_D = 1.524
HERMAN_E = 0.03159


@njit
def herman_f(x: float) -> float:
    """Herman's dimensionless stiffness function f(x); f(0) = 0.105223."""
    return (HERMAN_A * x * x + HERMAN_B * x + HERMAN_C) / (x * x + HERMAN_D * x + HERMAN_E)


# Antiderivative of x f(x), for the elastic energy U(delta) = int_0^delta k_n(s) s ds.
# x f(x) = A x + q1 + (p x + q) / ((x - r_plus)(x - r_minus)), both roots negative.
_Q1 = HERMAN_B - HERMAN_A * HERMAN_D
_P = HERMAN_C - HERMAN_A * HERMAN_E - _Q1 * HERMAN_D
_Q = -_Q1 * HERMAN_E
_DISC = math.sqrt(HERMAN_D * HERMAN_D - 4.0 * HERMAN_E)
_R_PLUS = 0.5 * (-HERMAN_D + _DISC)
_R_MINUS = 0.5 * (-HERMAN_D - _DISC)
_ALPHA = (_P * _R_PLUS + _Q) / (_R_PLUS - _R_MINUS)
_BETA = (_P * _R_MINUS + _Q) / (_R_MINUS - _R_PLUS)


def _series_coefficients(n_terms: int) -> np.ndarray:
    """Taylor coefficients c_n of f(x) = sum c_n x^n, from (x^2 + D x + E) f = A x^2 + B x + C."""
    c = np.zeros(n_terms)
    c[0] = HERMAN_C / HERMAN_E
    c[1] = (HERMAN_B - HERMAN_D * c[0]) / HERMAN_E
    c[2] = (HERMAN_A - HERMAN_D * c[1] - c[0]) / HERMAN_E
    for k in range(3, n_terms):
        c[k] = (-HERMAN_D * c[k - 1] - c[k - 2]) / HERMAN_E
    return c


# Below X_SERIES the closed form cancels O(X) terms to leave O(X^2) (relative error ~2e-14 / X), so
# G is summed as a series instead; its radius of convergence is |r_plus| = 0.0213, and at
# X < 0.002 sixteen terms are exact to ~1e-16.
_X_SERIES = 0.002
_SERIES = _series_coefficients(16)


@njit
def herman_x_f_integral(x: float) -> float:
    """G(X) = int_0^X s f(s) ds: a series for small X, the closed form above it."""
    if x <= 0.0:
        return 0.0
    if x < _X_SERIES:
        total = 0.0
        power = x * x
        for k in range(_SERIES.shape[0]):
            total += _SERIES[k] * power / (k + 2)
            power *= x
        return total
    return (
        0.5 * HERMAN_A * x * x
        + _Q1 * x
        + _ALPHA * math.log1p(x / (-_R_PLUS))
        + _BETA * math.log1p(x / (-_R_MINUS))
    )


def effective_modulus(E_i: float, nu_i: float, E_j: float, nu_j: float) -> float:
    """Contact modulus E_c: 1/E_c = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j."""
    return 1.0 / ((1.0 - nu_i**2) / E_i + (1.0 - nu_j**2) / E_j)


def effective_shear_modulus(E_i: float, nu_i: float, E_j: float, nu_j: float) -> float:
    """G_c: 1/G_c = 2(2 - nu_i)(1 + nu_i)/E_i + 2(2 - nu_j)(1 + nu_j)/E_j."""
    return 1.0 / (2.0 * (2.0 - nu_i) * (1.0 + nu_i) / E_i + 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / E_j)


def damping_beta(restitution: float) -> float:
    """beta = ln e / sqrt(ln^2 e + pi^2) (<= 0; zero for e = 1)."""
    log_e = np.log(restitution)
    return float(log_e / np.sqrt(log_e**2 + np.pi**2))


@njit
def normal_stiffness(delta: float, r_c: float, h_m: float, E_c: float) -> float:
    """Secant normal stiffness k_n = pi E_c h_m f(delta r_c / (2 h_m^2)), in N/m."""
    return math.pi * E_c * h_m * herman_f(delta * r_c / (2.0 * h_m * h_m))


@njit
def normal_elastic_energy(delta: float, r_c: float, h_m: float, E_c: float) -> float:
    """U(delta) = int_0^delta k_n(s) s ds, the energy stored by the normal spring, in J."""
    if delta <= 0.0:
        return 0.0
    a = r_c / (2.0 * h_m * h_m)
    return math.pi * E_c * h_m * herman_x_f_integral(a * delta) / (a * a)


@njit
def spring_scales(h_m: float, E_c: float, g_ratio: float):
    """``(k_scale, kt_ratio)`` = (pi E_c h_m, 6 G/E): k_n = k_scale f(x), k_t = kt_ratio k_n."""
    return math.pi * E_c * h_m, 6.0 * g_ratio


@njit
def contact_scales(r_c: float, h_m: float, m_eff: float, E_c: float, g_ratio: float, beta: float):
    """The factors of :func:`scaled_contact_force` that do not change while two bodies touch.

    Returns ``(x_scale, k_scale, kt_ratio, damp_n, damp_t)``: x = x_scale delta, k_n = k_scale f(x),
    k_t = kt_ratio k_n, gamma_n = damp_n sqrt(k_n), gamma_t = damp_t sqrt(k_n). The kernels compute
    them once per listed pair at each neighbour-list rebuild, which takes three divisions and a
    square root off the per-contact dependency chain.
    """
    x_scale = r_c / (2.0 * h_m * h_m)
    k_scale, kt_ratio = spring_scales(h_m, E_c, g_ratio)
    damp_n = -beta * math.sqrt(5.0 * m_eff)
    damp_t = 2.0 * damp_n * math.sqrt(g_ratio)
    return x_scale, k_scale, kt_ratio, damp_n, damp_t


@njit
def normal_damping_force(damp_n: float, sqrt_k_n: float, v_n: float) -> float:
    """Normal viscous force -gamma_n v_n, gamma_n = damp_n sqrt(k_n) (docs/model.md §2.2)."""
    return -(damp_n * sqrt_k_n) * v_n


@njit
def normal_force(k_n: float, delta: float, Fd_n: float) -> float:
    """Normal force on i along n: Herman's elastic k_n delta plus the damping ``Fd_n`` (§2.1)."""
    return k_n * delta + Fd_n


@njit
def tangential_spring(xi: float, u_t: float, dt: float) -> float:
    """Trial elongation of the tangential spring after one step: xi + u_t dt (§2.3)."""
    return xi + u_t * dt


@njit
def coulomb_slip(xi_trial: float, k_t: float, cap: float):
    """A spring force beyond the Coulomb cap mu |F_n|: the force sits on the cone and the spring
    is truncated to match it (§2.3). Returns ``(F_t, xi_new, dissipated)``; the slider
    dissipates cap |slip| and has no viscous term."""
    F_t = -cap if xi_trial > 0.0 else cap
    xi_new = -F_t / k_t
    return F_t, xi_new, cap * abs(xi_trial - xi_new)


@njit
def tangential_damping_force(damp_t: float, sqrt_k_n: float, u_t: float) -> float:
    """Tangential viscous force -gamma_t u_t, gamma_t = damp_t sqrt(k_n) (§2.2)."""
    return -(damp_t * sqrt_k_n) * u_t


@njit
def spring_energy(xi: float, kt_ratio: float, k_scale: float) -> float:
    """Energy of a tangential spring released when its contact opens: 1/2 k_t(0) xi^2, in the
    factors of :func:`contact_scales` (booked as Coulomb-slip dissipation)."""
    return 0.5 * kt_ratio * k_scale * herman_f(0.0) * xi * xi


@njit
def pair_kinematics(dx, dy, d, delta, r_i, r_j, vx_i, vy_i, w_i, vx_j, vy_j, w_j):
    """The contact frame and relative velocity of two touching disks i and j.

    ``(dx, dy)`` is x_i - x_j, ``d`` its length and ``delta`` the overlap. Returns ``(nx, ny, tx,
    ty, c_i, c_j, v_n, u_t)``: the unit normal n (from j to i) and tangent t = (-n_y, n_x), the
    distances c = r - delta/2 from each centre to the contact point, the normal relative velocity
    v_n = (v_i - v_j).n and the tangential velocity of the contact point u_t = (v_i - v_j).t -
    (c_i w_i + c_j w_j). The one home of these formulas for the force loop and the observables, so
    that both compute them in the same order, bit for bit. Scalars only (see ``pair_scales``).
    """
    inv_d = 1.0 / d
    nx = dx * inv_d
    ny = dy * inv_d
    tx = -ny
    ty = nx
    dvx = vx_i - vx_j
    dvy = vy_i - vy_j
    c_i = r_i - 0.5 * delta
    c_j = r_j - 0.5 * delta
    v_n = dvx * nx + dvy * ny
    u_t = dvx * tx + dvy * ty - (c_i * w_i + c_j * w_j)
    return nx, ny, tx, ty, c_i, c_j, v_n, u_t


@njit
def scaled_contact_force(
    delta: float,
    v_n: float,
    u_t: float,
    xi: float,
    x_scale: float,
    k_scale: float,
    kt_ratio: float,
    damp_n: float,
    damp_t: float,
    mu: float,
    dt: float,
):
    """:func:`contact_force` with the pair's constant factors from :func:`contact_scales`: the
    normal force and its damping, the tangential spring, then either Coulomb slip or the spring
    force with its damping."""
    k_n = k_scale * herman_f(x_scale * delta)
    k_t = kt_ratio * k_n
    sqrt_k_n = math.sqrt(k_n)

    Fd_n = normal_damping_force(damp_n, sqrt_k_n, v_n)
    F_n = normal_force(k_n, delta, Fd_n)

    xi_trial = tangential_spring(xi, u_t, dt)
    cap = mu * abs(F_n)
    spring = -k_t * xi_trial
    if abs(spring) > cap:
        F_t, xi_new, d_slip = coulomb_slip(xi_trial, k_t, cap)
        return F_n, F_t, xi_new, Fd_n, 0.0, d_slip, True
    Fd_t = tangential_damping_force(damp_t, sqrt_k_n, u_t)
    return F_n, spring + Fd_t, xi_trial, Fd_n, Fd_t, 0.0, False


@njit
def contact_force(
    delta: float,
    v_n: float,
    u_t: float,
    xi: float,
    r_c: float,
    h_m: float,
    m_eff: float,
    E_c: float,
    g_ratio: float,
    beta: float,
    mu: float,
    dt: float,
):
    """Forces of one contact over one step.

    Arguments: overlap ``delta`` (> 0), normal relative velocity ``v_n`` = (v_i - v_j).n (negative
    when approaching), tangential relative velocity ``u_t`` at the contact point, the tangential
    spring elongation ``xi`` carried from the previous step, the geometry (r_c, h_m), the reduced
    mass, and the pair's E_c, G_c/E_c, damping beta and Coulomb coefficient mu.

    Returns ``(F_n, F_t, xi_new, Fd_n, Fd_t, d_slip, slipping)``: the normal force on i along n
    (positive = repulsive; no clipping, so it can turn slightly attractive as the pair separates),
    the tangential force on i along t, the new spring elongation, the viscous parts of F_n and F_t
    (their work is booked by the integrator with mid-step velocities, which makes it exact), and
    the energy dissipated by Coulomb slip this step (>= 0). Computed as
    :func:`scaled_contact_force` of :func:`contact_scales`, the kernels' own path.
    """
    x_scale, k_scale, kt_ratio, damp_n, damp_t = contact_scales(r_c, h_m, m_eff, E_c, g_ratio, beta)
    return scaled_contact_force(
        delta, v_n, u_t, xi, x_scale, k_scale, kt_ratio, damp_n, damp_t, mu, dt
    )
