"""Closed-form gaits of the point-mass model (Bertram et al. 1999): circular
pendulum arcs pasted to parabolic flights.  Used as the exact reference for
shooting on the point-mass model."""

from __future__ import annotations

import math

from scipy.special import ellipkinc


def _swing_time(rate0: float, angle: float, arm: float, g: float) -> float:
    """Time for a pendulum (length `arm`) leaving the bottom at `rate0` to reach `angle`.

    With k^2 = l rate0^2 / (4 g): sin(theta/2) = k sin(phi) for k < 1 and
    t = sqrt(l/g) F(phi, k^2) (incomplete elliptic integral of the first kind).
    For k >= 1 (over the top) use theta/2 = psi, t = sqrt(l/g)/k F(psi, 1/k^2).
    """
    k2 = arm * rate0**2 / (4 * g)
    if k2 < 1:
        s = math.sin(angle / 2) / math.sqrt(k2)
        if s > 1 + 1e-15:
            raise ValueError("the pendulum does not reach that angle")
        phi = math.asin(min(s, 1.0))
        return math.sqrt(arm / g) * float(ellipkinc(phi, k2))
    return math.sqrt(arm / g) / math.sqrt(k2) * float(ellipkinc(angle / 2, 1 / k2))


def point_mass_continuous(rate0: float, arm: float, mass: float, g: float = 9.81) -> dict:
    """Continuous contact: swing from the bottom at `rate0` up to rest and regrasp.

    Requires rate0 < 2 sqrt(g / l).
    """
    if not abs(rate0) < 2 * math.sqrt(g / arm):
        raise ValueError(
            f"continuous contact needs |rate| < 2 sqrt(g/l) = {2 * math.sqrt(g / arm)}"
        )
    top = math.acos(1 - arm * rate0**2 / (2 * g))
    t = _swing_time(abs(rate0), top, arm, g)
    return {
        "section_time": t,
        "stride_period": 2 * t,
        "stride_length": 2 * arm * math.sin(top),
        "section_angle": top,
        "energy": 0.5 * mass * (arm * rate0) ** 2 - mass * g * arm,
    }


def point_mass_ricochet(
    rate0: float, release: float, arm: float, mass: float, g: float = 9.81
) -> dict:
    """Ricochet: release at angle `release` (rad) and fly to the apex of the parabola.

    Requires 0 < release < arccos(1 - l rate0^2 / (2 g)) (the swing reaches the release).
    """
    c = 1 - arm * rate0**2 / (2 * g)
    reach = math.pi if c <= -1 else math.acos(c)
    if not 0 < release < reach:
        raise ValueError(f"release must be in (0, {math.degrees(reach)}) degrees")
    rate_rel2 = rate0**2 - 2 * g / arm * (1 - math.cos(release))
    rate_rel = math.sqrt(rate_rel2)
    t_rel = _swing_time(rate0, release, arm, g)
    vx, vy = arm * rate_rel * math.cos(release), arm * rate_rel * math.sin(release)
    t_flight = vy / g
    x_apex = arm * math.sin(release) + vx * t_flight
    return {
        "release_time": t_rel,
        "section_time": t_rel + t_flight,
        "stride_period": 2 * (t_rel + t_flight),
        "stride_length": 2 * x_apex,
        "energy": 0.5 * mass * (arm * rate0) ** 2 - mass * g * arm,
    }
