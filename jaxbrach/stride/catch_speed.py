"""The catch speed of perturbed massive-hand gaits, located on its own.

For a gait whose catch is tangential (the swing hand arrives at the top of its path with
zero velocity), a perturbed start either lifts the hand's peak above the ceiling -- the
hand then crosses y = 0 on its way up with a small speed, where a real hand grabs -- or
leaves it below (a miss).  This module finds that first upward crossing directly: the
pinned swing (and, for ricochet, the release at theta_1 = theta_rel and the flight) is
integrated to the swing hand's first peak at or above the ceiling (vertical velocity
downwards; a peak below it is passed by, through the next trough), then integrated
backwards from the peak to h = 0.  Starting from the peak makes the crossing robust: a hand
that rises only ~1e-6 m above the ceiling goes up and down within one integrator step, so
a forward crossing event (which sees signs at step ends) can miss it, while going back
from the peak the height changes sign exactly once.  It is independent of the stride map's
catch events (`stride_map`), and agrees with them (tests/test_stability.py).

`catch_speed_fit` fits log(speed) against log(eps) for energy-adding perturbations.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..hybrid import stages as st
from ..hybrid.phases import Integrator, release_gap, run_to_event
from ..infra.jit import jit
from ..model.chain import Chain

CATCH_EPS = tuple(np.logspace(-6, -4, 5))  # relative kinetic-energy perturbations
MAX_PEAKS = 4  # low hand peaks passed by before the crossing counts as missed
BACK_T = 0.25  # s: the longest backward search from a peak to the crossing


def _hand_cond(free: bool, what: int):
    """Swing-hand height (what = 0) or vertical velocity (what = 1)."""

    def cond(t, y, args, **kwargs):
        _, (kin, _) = args
        return st.swing_hand(kin, y, free)[what]

    return cond


def _cond_release(t, y, args, **kwargs):
    """sign * theta_1 - theta_rel (`release_gap`; up)."""
    _, (_, (sign, release)) = args
    return release_gap(y, release, sign)


_HEIGHT = {f: _hand_cond(f, 0) for f in (False, True)}
_VY = {f: _hand_cond(f, 1) for f in (False, True)}


@jit
def _phase(model, free, y0, t0, which, direction, integ, extra):
    """One phase from (t0, y0) to an event: `which` "vy", "height" or "release"."""
    cond = {"vy": _VY[free], "height": _HEIGHT[free], "release": _cond_release}[which]
    kin = st.Kin.of(model)
    t, y, ok, _ = run_to_event(model, free, y0, t0, cond, direction, integ, (kin, extra))
    h, vy, vel, _ = st.swing_hand(kin, y, free)
    return t, y, ok, h, jnp.sqrt(jnp.sum(vel**2))


@dataclasses.dataclass(frozen=True)
class Crossing:
    """The swing hand's first upward crossing of the ceiling: time (s), speed (m/s), the
    peak height above the ceiling (m) it came from; `caught` False for a miss."""

    caught: bool
    time: float = math.nan
    speed: float = math.nan
    peak_height: float = math.nan


def hand_crossing(
    model: Chain, gait: Gait, y0, release: float = 0.0, integ: Integrator | None = None
) -> Crossing:
    """Where the swing hand of the pinned start `y0` first rises through y = 0."""
    integ = integ if integ is not None else Integrator()
    anon = model.anonymous().with_known_compliance()
    y, t, free = jnp.asarray(y0, jnp.float64), jnp.zeros(()), False
    sign = 1.0 if float(y[model.n]) >= 0 else -1.0
    extra = (jnp.asarray(sign), jnp.asarray(release, jnp.float64))
    if gait.ricochet:
        t, y, ok, _, _ = _phase(anon, False, y, t, "release", True, integ, extra)
        if not bool(ok):
            return Crossing(False)
        y, free = anon.release(y), True
    for _ in range(MAX_PEAKS):
        t, y, ok, h, _ = _phase(anon, free, y, t, "vy", False, integ, extra)
        if not bool(ok):
            return Crossing(False)
        if float(h) >= 0.0:
            back = dataclasses.replace(integ, t_max=-BACK_T, event_root="bisection")
            tc, _, okc, _, speed = _phase(anon, free, y, t, "height", None, back, extra)
            if not bool(okc):
                return Crossing(False)
            return Crossing(True, float(tc), float(speed), float(h))
        t, y, ok, _, _ = _phase(anon, free, y, t, "vy", True, integ, extra)  # the trough
        if not bool(ok):
            return Crossing(False)
    return Crossing(False)


def catch_speed_fit(
    model: Chain,
    gait: Gait,
    rates,
    release: float | None = None,
    eps=CATCH_EPS,
    integ: Integrator | None = None,
) -> dict:
    """The catch speed of energy-adding perturbations: the start rates scaled by
    sqrt(1 + eps) (mid-swing kinetic energy up by the relative amount eps), the hand's
    first upward crossing of the ceiling located for each (`hand_crossing`), and the slope
    of log(speed) against log(eps) (least squares over those that crossed; ~0.5 for a
    tangential catch).

    Arguments:
        model: a model with massive hands (two-, three-, five-link).
        gait: the gait.
        rates: its mid-swing rates (1/s).
        release: its release angle (rad), for ricochet.
        eps: the relative kinetic-energy perturbations (default 1e-6 ... 1e-4).
        integ: the integration settings (default `Integrator()`).

    Returns:
        A dict: "exponent", "prefactor" (speed = prefactor * eps^exponent, m/s),
        "fit_residual" (max |log residual|), "eps", "catch_speed" (m/s per eps, None for a
        miss), "peak_height" (m above the ceiling), "range", "perturbation"; the exponent
        is None when fewer than 3 perturbed hands crossed.
    """
    model, gait = as_model(model), as_gait(gait)
    rates, eps = np.asarray(rates, float), np.asarray(eps, float)
    rel = float(release) if gait.ricochet else 0.0
    cross = [
        hand_crossing(
            model, gait, np.concatenate([np.zeros(model.n), rates * math.sqrt(1 + e)]), rel, integ
        )
        for e in eps
    ]
    speeds = np.asarray([c.speed for c in cross])
    good = np.asarray([c.caught for c in cross]) & np.isfinite(speeds) & (speeds > 0)
    out = {
        "exponent": None,
        "prefactor": None,
        "fit_residual": None,
        "eps": eps.tolist(),
        "catch_speed": [float(c.speed) if g else None for c, g in zip(cross, good, strict=True)],
        "peak_height": [
            float(c.peak_height) if g else None for c, g in zip(cross, good, strict=True)
        ],
        "range": [float(eps.min()), float(eps.max())],
        "perturbation": "rates * sqrt(1 + eps): mid-swing kinetic energy * (1 + eps)",
    }
    if np.count_nonzero(good) >= 3:
        x, y = np.log(eps[good]), np.log(speeds[good])
        slope, icpt = np.polyfit(x, y, 1)
        out |= {
            "exponent": float(slope),
            "prefactor": float(np.exp(icpt)),
            "fit_residual": float(np.max(np.abs(y - (slope * x + icpt)))),
        }
    return out
