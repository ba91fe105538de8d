"""Basal friction, the rules of docs/model.md §4: one function per rule, for one body and one step.

Every rule sees a body of mass ``m`` under the normal load N = m g, with velocity (vx, vy) of
magnitude ``speed`` at the start of the step and the step's in-plane force (Fx, Fy) (contacts,
walls, external forces and the drive). Each returns

    ``(held, moves, vnx, vny, vbx, vby, fbx, fby, dissipated)``

``held``: the rule held or stopped the body this step; ``moves``: the body is moved by dt (vnx,
vny), its new velocity, and each force's work is booked with (vbx, vby) (the mean velocity for a
free step, the new one for a step from a standing start); otherwise its velocity is set to zero
and it stays put. (fbx, fby) is the basal friction force, ``dissipated`` the basal dissipation
booked for a held or stopped body before the work terms (its kinetic energy, or what the stop
destroys: sum F . dx - (KE after - KE before)).

The rules act on translation only; :func:`basal_spin_torque` is the optional Coulomb torque on
the spin. The kernel (:mod:`dem_core.engine.integrator`) calls them as a LIGGGHTS basal fix's
``post_force`` (``coulomb``, ``coulomb_before_drive``, ``stop``) or ``end_of_step``
(``stop_end_of_step``), between the force computation and the final integration.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..support.errors import ConfigError
from ..support.jit import njit
from ..support.schema import Choice, validate

#: The basal-friction rules (``basal_friction.rule``; docs/model.md, "Basal friction"):
#: ``coulomb`` holds a slow body only while its load is at most mu_s N (independent of dt);
#: ``stop`` is the paper's sentence as written (every body slower than v' is stopped, whatever its
#: load; the stop zeroes the half-step velocity, as a LIGGGHTS fix in ``post_force``);
#: ``stop_end_of_step`` zeroes the full-step velocity instead (a fix in ``end_of_step``);
#: ``coulomb_before_drive`` is ``coulomb`` with the hold tested before the external forces (the
#: drive) are added, as a LIGGGHTS basal fix ordered before ``fix addforce``: a held intruder then
#: creeps at F0 dt / m.
BASAL_RULES = ("coulomb", "stop", "stop_end_of_step", "coulomb_before_drive")


#: The kernel's integer of each rule name: its index in :data:`BASAL_RULES`.
BASAL_RULE_INDEX: dict[str, int] = {name: i for i, name in enumerate(BASAL_RULES)}


def check_basal_rule(value: Any, field: str = "basal_friction.rule") -> str:
    """``value`` if it names a basal rule, else a :class:`ConfigError` naming ``field`` and the
    accepted names."""
    if type(value) is str and value in BASAL_RULE_INDEX:  # a name of the table: nothing to word
        return value
    return validate(Choice(BASAL_RULES), value, ConfigError, field)


def basal_rule_index(value: Any, field: str = "basal_friction.rule") -> int:
    """The kernel's integer for a basal rule name (its index in :data:`BASAL_RULES`), validated."""
    return BASAL_RULE_INDEX[check_basal_rule(value, field)]


# The kernel's ``basal_rule`` is the index of the rule's name in ``BASAL_RULES``. The rules are
# inlined into the kernel's per-body loop (``inline="always"``, at Numba's level): the loop then
# makes no call per body, as when the rules were written inside it.
BASAL_COULOMB = 0
BASAL_STOP = 1
BASAL_STOP_END = 2
BASAL_COULOMB_BEFORE_DRIVE = 3
assert BASAL_RULES == ("coulomb", "stop", "stop_end_of_step", "coulomb_before_drive")


@njit(inline="always")
def friction_against(ux: float, uy: float, u_mag: float, normal_load: float, mu: float):
    """The friction force -mu N u/|u| opposing the direction u (|u| = ``u_mag`` > 0)."""
    along = -mu * normal_load / u_mag  # one division per body: the update is hot
    return along * ux, along * uy


@njit(inline="always")
def coulomb_force(vx, vy, speed, Lx, Ly, normal_load, mu_s, mu_d, speed_threshold):
    """Static/dynamic Coulomb friction on a body at speed |v| under the load L = (Lx, Ly).

    Returns ``(fbx, fby, held)``: sliding (|v| > v') -mu_d N v/|v|; held (|v| <= v' and
    |L| <= mu_s N), where static friction cancels the load, -L; otherwise breaking loose,
    -mu_d N L/|L|.
    """
    if speed > speed_threshold:
        fbx, fby = friction_against(vx, vy, speed, normal_load, mu_d)
        return fbx, fby, False
    F_mag = math.sqrt(Lx * Lx + Ly * Ly)
    if F_mag <= mu_s * normal_load:
        return -Lx, -Ly, True
    fbx, fby = friction_against(Lx, Ly, F_mag, normal_load, mu_d)
    return fbx, fby, False


@njit(inline="always")
def basal_coulomb(
    vx, vy, speed, Fx, Fy, Lx, Ly, m, dt_over_m, normal_load, mu_s, mu_d, speed_threshold
):  # fmt: skip
    """``coulomb``: the friction of :func:`coulomb_force`; a held body stays put, a free one is
    updated. A sliding body whose friction would reverse its velocity is held instead. The load
    L is the whole force (Fx, Fy) under ``coulomb``, the contact and wall forces alone under
    ``coulomb_before_drive``. ``dt_over_m`` is dt / m (the kernel keeps it per body: a division
    less per body and step)."""
    vnx = vx
    vny = vy
    vbx = 0.0
    vby = 0.0
    fbx, fby, held = coulomb_force(vx, vy, speed, Lx, Ly, normal_load, mu_s, mu_d, speed_threshold)
    if not held:
        vnx = vx + (Fx + fbx) * dt_over_m
        vny = vy + (Fy + fby) * dt_over_m
        if (
            speed > speed_threshold
            and vnx * vx + vny * vy < 0.0
            and math.sqrt(Lx * Lx + Ly * Ly) <= mu_s * normal_load
        ):
            held = True  # friction would reverse the motion: it stops instead
        vbx = 0.5 * (vx + vnx)
        vby = 0.5 * (vy + vny)
    if held:
        return True, False, vnx, vny, vbx, vby, fbx, fby, 0.5 * m * speed * speed
    return False, True, vnx, vny, vbx, vby, fbx, fby, 0.0


@njit(inline="always")
def basal_coulomb_before_drive(
    vx, vy, speed, fx, fy, ex, ey, m, dt_over_m, normal_load, mu_s, mu_d, speed_threshold, dt
):  # fmt: skip
    """``coulomb_before_drive``: the hold of :func:`basal_coulomb` tested on the contact and
    wall force (fx, fy) alone, the external force (ex, ey) added after it (a basal fix ordered
    before ``fix addforce``). A held body with an external force is moved from rest by it: it
    creeps at |F_e| dt / m. Without one (every grain) this is :func:`basal_coulomb`, bit for bit.
    """
    held, moves, vnx, vny, vbx, vby, fbx, fby, dissipated = basal_coulomb(
        vx, vy, speed, fx + ex, fy + ey, fx, fy, m, dt_over_m, normal_load, mu_s, mu_d,
        speed_threshold,
    )  # fmt: skip
    if held and (ex != 0.0 or ey != 0.0):
        # static friction cancels the load it saw; the external force moves the body from rest.
        vnx = ex * dt_over_m
        vny = ey * dt_over_m
        dissipated = (ex * vnx + ey * vny) * dt - 0.5 * m * (vnx * vnx + vny * vny - speed * speed)
        return True, True, vnx, vny, vnx, vny, -fx, -fy, dissipated
    return held, moves, vnx, vny, vbx, vby, fbx, fby, dissipated


@njit(inline="always")
def paper_basal_force(vx, vy, speed, normal_load, mu_s, mu_d, speed_threshold):
    """The paper's basal force along -u: dynamic (-mu_d N u/|u|) above v', static
    (-mu_s N u/|u|) below it, none at rest."""
    if speed > speed_threshold:
        return friction_against(vx, vy, speed, normal_load, mu_d)
    if speed > 0.0:
        return friction_against(vx, vy, speed, normal_load, mu_s)
    return 0.0, 0.0


@njit(inline="always")
def _stopped(vx, vy, vnx, vny, speed, Fx, Fy, fbx, fby, m, held, dt):
    """The result of a stop rule: a stopped body moves by dt vn from a standing start, each
    force's work booked with that displacement, and what the stop destroys is dissipated."""
    if held:
        dissipated = ((Fx + fbx) * vnx + (Fy + fby) * vny) * dt - 0.5 * m * (
            vnx * vnx + vny * vny - speed * speed
        )
        return True, True, vnx, vny, vnx, vny, fbx, fby, dissipated
    return False, True, vnx, vny, 0.5 * (vx + vnx), 0.5 * (vy + vny), fbx, fby, 0.0


@njit(inline="always")
def basal_stop(vx, vy, speed, Fx, Fy, m, normal_load, mu_s, mu_d, speed_threshold, dt):
    """``stop``, the paper's sentence as written: the force of :func:`paper_basal_force`, and a
    body at or below v' stopped (its half-step velocity zeroed, in ``post_force``) before the
    usual update: a loaded slow body creeps at |F + F_b| dt / m."""
    fbx, fby = paper_basal_force(vx, vy, speed, normal_load, mu_s, mu_d, speed_threshold)
    half_kick = 0.5 * dt / m
    kx = (Fx + fbx) * half_kick
    ky = (Fy + fby) * half_kick
    held = speed <= speed_threshold
    if held:
        vnx = 2.0 * kx
        vny = 2.0 * ky
    else:
        vnx = vx + 2.0 * kx
        vny = vy + 2.0 * ky
    return _stopped(vx, vy, vnx, vny, speed, Fx, Fy, fbx, fby, m, held, dt)


@njit(inline="always")
def basal_stop_end_of_step(
    vx, vy, speed, Fx, Fy, m, normal_load, mu_s, mu_d, speed_threshold, dt
):  # fmt: skip
    """``stop_end_of_step``: the force of :func:`basal_stop`, the stop applied to the full-step
    velocity v + dt/2 F/m (a fix's ``end_of_step``): the creep is half that of ``stop``."""
    fbx, fby = paper_basal_force(vx, vy, speed, normal_load, mu_s, mu_d, speed_threshold)
    half_kick = 0.5 * dt / m
    kx = (Fx + fbx) * half_kick
    ky = (Fy + fby) * half_kick
    hx = vx + kx
    hy = vy + ky
    held = hx * hx + hy * hy <= speed_threshold * speed_threshold
    if held:
        vnx = kx
        vny = ky
    else:
        vnx = hx + kx
        vny = hy + ky
    return _stopped(vx, vy, vnx, vny, speed, Fx, Fy, fbx, fby, m, held, dt)


@njit(inline="always")
def basal_friction(
    rule, vx, vy, speed, fx, fy, ex, ey, m, dt_over_m, normal_load, mu_s, mu_d, speed_threshold,
    dt,
):  # fmt: skip
    """Basal friction on one body under rule ``rule`` (a BASAL_* index): the contact and wall
    force (fx, fy), the external force (ex, ey), the mass m and dt / m. Returns the tuple of the
    module docstring."""
    Fx = fx + ex
    Fy = fy + ey
    if rule == BASAL_COULOMB:
        return basal_coulomb(
            vx, vy, speed, Fx, Fy, Fx, Fy, m, dt_over_m, normal_load, mu_s, mu_d, speed_threshold
        )
    if rule == BASAL_COULOMB_BEFORE_DRIVE:
        return basal_coulomb_before_drive(
            vx, vy, speed, fx, fy, ex, ey, m, dt_over_m, normal_load, mu_s, mu_d,
            speed_threshold, dt,
        )  # fmt: skip
    if rule == BASAL_STOP:
        return basal_stop(vx, vy, speed, Fx, Fy, m, normal_load, mu_s, mu_d, speed_threshold, dt)
    return basal_stop_end_of_step(
        vx, vy, speed, Fx, Fy, m, normal_load, mu_s, mu_d, speed_threshold, dt
    )


@njit(inline="always")
def basal_spin_torque(w, T, radius, normal_load, mu_s, mu_d, speed_threshold):
    """The optional Coulomb torque on the spin (``spin_torque``): that of a uniformly loaded
    flat disk, (2/3) mu N r, with rim speed |omega| r against v'. Returns ``(torque, held)``:
    a spin held by static friction (|T| <= mu_s (2/3) N r below v') is stopped."""
    lever = (2.0 / 3.0) * radius * normal_load
    if abs(w) * radius > speed_threshold:
        return (-mu_d * lever if w > 0.0 else mu_d * lever), False
    if abs(T) <= mu_s * lever:
        return 0.0, True
    return (-mu_d * lever if T > 0.0 else mu_d * lever), False


@njit
def _sampled_basal_force(rule, fx, fy, vx, vy, ex, ey, normal_load, mu_s, mu_d, v_thr, out):
    for k in range(fx.shape[0]):
        speed = math.sqrt(vx[k] * vx[k] + vy[k] * vy[k])
        if rule == BASAL_COULOMB or rule == BASAL_COULOMB_BEFORE_DRIVE:
            Lx = fx[k]
            Ly = fy[k]
            if rule == BASAL_COULOMB_BEFORE_DRIVE:
                Lx -= ex[k]
                Ly -= ey[k]
            bx, by, held = coulomb_force(
                vx[k], vy[k], speed, Lx, Ly, normal_load[k], mu_s[k], mu_d[k], v_thr[k]
            )
        else:
            bx, by = paper_basal_force(
                vx[k], vy[k], speed, normal_load[k], mu_s[k], mu_d[k], v_thr[k]
            )
            held = speed <= v_thr[k]
        out[0, k] = bx
        out[1, k] = by
        out[2, k] = 1.0 if held else 0.0


def basal_force(
    fx, fy, vx, vy, mass, gravity, mu_s, mu_d, speed_threshold, basal_rule: str | int = "coulomb",
    external_fx=0.0, external_fy=0.0,
):  # fmt: skip
    """The basal friction force of rule ``basal_rule`` on bodies (or samples of one body) under
    the in-plane load (fx, fy) at velocity (vx, vy): ``(bx, by, held)``, arrays of the inputs'
    broadcast shape. ``basal_rule`` is a name of :data:`BASAL_RULES` or the kernel's index of
    one, as a System resolved it (``system.intruder_basal_rule_index``: no name is matched
    again). The force law of the kernel's rules (:func:`coulomb_force`,
    :func:`paper_basal_force`), evaluated on a state rather than over a step:

    * ``coulomb``: sliding, held (b = -F) or breaking loose, on the whole load;
    * ``coulomb_before_drive``: the same on the load less its external part (``external_fx``,
      ``external_fy``: the drive), so a held body keeps the external force (b = -(F - F_e));
    * ``stop``, ``stop_end_of_step``: -mu N v/|v| (mu_d above v', mu_s below, none at rest), with
      ``held`` the bodies at or below v' (the ones the step stops).
    """
    if type(basal_rule) is int and 0 <= basal_rule < len(BASAL_RULES):
        rule = basal_rule  # an index, resolved where the rule entered
    else:
        rule = basal_rule_index(basal_rule, "basal_rule")
    arrays = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (fx, fy, vx, vy, external_fx, external_fy,
                                                    np.multiply(mass, gravity), mu_s, mu_d,
                                                    speed_threshold))
    )  # fmt: skip
    shape = arrays[0].shape
    flat = [np.ascontiguousarray(a).reshape(-1) for a in arrays]
    out = np.empty((3, flat[0].shape[0]))
    _sampled_basal_force(rule, *flat, out)
    return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape) != 0.0


__all__ = [
    "BASAL_COULOMB",
    "BASAL_COULOMB_BEFORE_DRIVE",
    "BASAL_STOP",
    "BASAL_STOP_END",
    "basal_coulomb",
    "basal_coulomb_before_drive",
    "basal_force",
    "basal_friction",
    "basal_spin_torque",
    "basal_stop",
    "basal_stop_end_of_step",
    "coulomb_force",
    "friction_against",
    "paper_basal_force",
]
