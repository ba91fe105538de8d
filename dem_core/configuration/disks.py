"""The bodies' one geometric formula: a disk's mass (uniform density, a short cylinder)."""

from __future__ import annotations

import math

import numpy as np


def disk_mass(density, radius, height):
    """m = rho pi r^2 h (kg) of a disk of ``radius`` and ``height`` (m) and ``density``
    (kg/m^3); numbers or numpy arrays, as given."""
    pi = np.pi if isinstance(radius, np.ndarray) else math.pi
    return density * pi * radius**2 * height


__all__ = ["disk_mass"]
