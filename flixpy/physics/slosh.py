"""Propellant slosh spring-mass model (docs/equations.md §9)."""

from __future__ import annotations

import numpy as np

from .rigid import skew

__all__ = ["scaled_frequency", "axial_load_moment", "coupled_frequency_at_cg"]


def scaled_frequency(freq_1g: float, accel: float, g: float) -> float:
    """Slosh frequency at acceleration ``accel``: ``w = w_1g sqrt(|accel|/g)`` (§9.1)."""
    if g <= 0:
        raise ValueError("gravity must be positive to scale slosh frequencies")
    return float(freq_1g * np.sqrt(abs(accel) / g))


def axial_load_moment(mass: float, accel0) -> np.ndarray:
    """Moment on the vehicle per unit slosh displacement (y_s, z_s) (§9.2).

    The displaced mass carries its share of the trim specific force A0, so
    ``M = -m_s d x A0``.  Returns a (3, 2) matrix: columns per unit y_s and z_s.
    """
    A = np.asarray(accel0, float)
    return -mass * np.column_stack([skew([0.0, 1.0, 0.0]) @ A, skew([0.0, 0.0, 1.0]) @ A])


def coupled_frequency_at_cg(freq: float, damping: float, slosh_mass: float,
                            total_mass: float) -> complex:
    """Eigenvalue of one slosh mass at the CG of a free, otherwise still body (§9.3).

    With ``mu = 1 - m_s/m`` the lateral equation is
    ``mu y'' + 2 zeta w y' + w^2 y = 0``.  Returns the root with positive
    imaginary part.
    """
    mu = 1.0 - slosh_mass / total_mass
    roots = np.roots([mu, 2.0 * damping * freq, freq ** 2])
    return complex(roots[np.argmax(roots.imag)])
