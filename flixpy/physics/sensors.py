"""Sensor geometry: gyros, accelerometers, vanes (docs/equations.md §12)."""

from __future__ import annotations

import numpy as np

from .rigid import skew, wind_axes

__all__ = ["AXES", "axis_vector", "vane_partials"]

AXES = {"roll": 0, "x": 0, "pitch": 1, "y": 1, "yaw": 2, "z": 2}


def axis_vector(name: str) -> np.ndarray:
    """Unit body axis for a gyro (Roll/Pitch/Yaw) or accelerometer (X/Y/Z) (§12)."""
    key = name.strip().lower().split("-")[0]
    if key not in AXES:
        raise KeyError(name)
    e = np.zeros(3)
    e[AXES[key]] = 1.0
    return e


def vane_partials(V0: float, alpha0: float, beta0: float, location_minus_cg):
    """Flow-angle sensitivities of a vane (§12.3).

    ``alpha_v = alpha_air + e_alpha.(w x rho + phi eta_dot + V0 e0 x eps)/(V0 cos^2 b0)``
    ``beta_v  = beta_air  + e_beta .(w x rho + phi eta_dot + V0 e0 x eps)/V0``

    Returns
    -------
    ka, kb : ndarray, shape (3,)
        Row vectors applied to a local velocity perturbation (ft/s).
    Wa, Wb : ndarray, shape (3,)
        Rows applied to the body rates (p, q, r): the ``w x rho`` term.
    Ra, Rb : ndarray, shape (3,)
        Rows applied to a local structural rotation ``eps`` (rad).
    """
    e0, ea, eb = wind_axes(alpha0, beta0)
    ka = ea / (V0 * np.cos(beta0) ** 2)
    kb = eb / V0
    rho = np.asarray(location_minus_cg, float)
    # w x rho = -rho x w = -skew(rho) w
    Wa = ka @ (-skew(rho))
    Wb = kb @ (-skew(rho))
    # V0 e0 x eps = V0 skew(e0) eps
    Ra = ka @ (V0 * skew(e0))
    Rb = kb @ (V0 * skew(e0))
    return ka, kb, Wa, Wb, Ra, Rb
