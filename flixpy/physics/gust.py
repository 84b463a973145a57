"""Wind-gust direction and induced flow angles (docs/equations.md §10)."""

from __future__ import annotations

import numpy as np

from .rigid import wind_axes

__all__ = ["gust_direction", "gust_flow_partials"]


def gust_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Unit vector, in body axes, of the direction the gust comes FROM (§10.1).

    ``d = (cos E, sin E cos A, sin E sin A)``: E from the +x axis, A from +y
    toward +z.  The air moves along ``-d``.
    """
    return np.array([np.cos(elevation), np.sin(elevation) * np.cos(azimuth),
                     np.sin(elevation) * np.sin(azimuth)])


def gust_flow_partials(azimuth: float, elevation: float, V0: float,
                       alpha0: float = 0.0, beta0: float = 0.0) -> tuple[float, float, float]:
    """Change of air-relative alpha, beta (rad) and airspeed (ft/s) per ft/s of gust (§10.2).

    The air-relative velocity changes by ``+d V_g``; projected on the wind axes:
    ``alpha_w = e_alpha . d / (V0 cos^2 beta0)``, ``beta_w = e_beta . d / V0``,
    ``V_w = e0 . d``.  At alpha0 = beta0 = 0 this is
    ``alpha_w = sinE sinA / V0``, ``beta_w = sinE cosA / V0``, ``V_w = cosE``.
    """
    d = gust_direction(azimuth, elevation)
    e0, ea, eb = wind_axes(alpha0, beta0)
    return (float(ea @ d / (V0 * np.cos(beta0) ** 2)), float(eb @ d / V0), float(e0 @ d))
