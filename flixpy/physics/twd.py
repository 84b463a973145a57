"""Tail-wags-dog reactions and nozzle load torque (docs/equations.md §8).

The nozzle (mass m_e, inertia I_e about the gimbal, CG a distance l_e behind
the gimbal along -u0) turns by delta about the hinge axis h.  Its CG moves by
``-l_e delta (h x u0)`` relative to the vehicle.
"""

from __future__ import annotations

import numpy as np

from .rigid import skew

__all__ = ["reaction_per_accel", "pendulum_moment_per_deflection", "load_torque_terms",
           "twd_zero"]


def reaction_per_accel(mass: float, inertia: float, arm: float, h, u0,
                       gimbal_minus_cg) -> tuple[np.ndarray, np.ndarray]:
    """Force and CG moment on the vehicle per unit gimbal acceleration (§8.1).

    ``F = m_e l_e (h x u0) * delta_ddot`` (applied at the gimbal) and
    ``M = -I_e h delta_ddot + (r_g - r_cg) x F``.

    Returns
    -------
    F, M : ndarray, shape (3,)
        lb and ft-lb per rad/s^2.
    """
    h = np.asarray(h, float)
    F = mass * arm * np.cross(h, u0)
    M = -inertia * h + skew(gimbal_minus_cg) @ F
    return F, M


def pendulum_moment_per_deflection(mass: float, arm: float, h, u0, accel0) -> np.ndarray:
    """Moment on the vehicle from the displaced nozzle CG in the trim specific force (§8.1).

    ``M = -m_e d x A0`` with ``d = -l_e delta (h x u0)``, i.e.
    ``M = m_e l_e ((h x u0) x A0)`` per rad.
    """
    return mass * arm * np.cross(np.cross(h, u0), np.asarray(accel0, float))


def load_torque_terms(mass: float, inertia: float, arm: float, h, u0,
                      accel0) -> tuple[np.ndarray, np.ndarray, float]:
    """Coefficients of the load torque on the nozzle about its hinge (§8.2).

    ``T_L = w_rot . omega_dot_local + w_acc . a_g + k_delta * delta`` with
    ``w_rot = -I_e h``, ``w_acc = m_e l_e (h x u0)`` (a_g: specific force at the
    gimbal point) and ``k_delta = m_e l_e h . ((h x u0) x A0)``.

    Returns
    -------
    w_rot, w_acc : ndarray, shape (3,)
    k_delta : float
        ft-lb per rad (the hanging-pendulum stiffness, negative for an aft
        nozzle under forward acceleration).
    """
    h = np.asarray(h, float)
    hu = np.cross(h, u0)
    return -inertia * h, mass * arm * hu, float(mass * arm * h @ np.cross(hu, np.asarray(accel0, float)))


def twd_zero(thrust: float, lever: float, mass: float, inertia: float, arm: float,
             pendulum: float = 0.0) -> float:
    """Closed-form single-plane TWD zero frequency (rad/s) (§8.3).

    The moment per deflection is ``-[T l + k_p + (I_e + m_e l_e l) s^2] delta``,
    zero at ``sqrt((T l + k_p)/(I_e + m_e l_e l))``; ``l`` is the gimbal-to-CG
    distance and ``k_p`` the pendulum term ``m_e l_e A_x`` (optional).
    """
    return float(np.sqrt((thrust * lever + pendulum) / (inertia + mass * arm * lever)))
