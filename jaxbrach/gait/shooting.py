"""The shooting map: mid-swing rates (and release angle) -> symmetry residual at the section."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..hybrid import phases as ph
from ..hybrid.results import RESULTS
from ..infra.arrays import traced
from ..infra.jit import jit
from ..model.chain import Chain
from .gaits import Gait
from .inputs import as_gait, as_model
from .symmetry import continuous_section_uses_rate, fix_conditions


class HalfStride(eqx.Module):
    """The half stride from the mid-swing symmetric state to the section."""

    t_release: jnp.ndarray
    y_release: jnp.ndarray  # pinned state at release (= section state for continuous)
    t_section: jnp.ndarray
    y_section: jnp.ndarray  # free state (ricochet) or pinned state (continuous)
    status: RESULTS  # successful, no_release or no_section


def initial_state(model: Chain, rates):
    """The pinned mid-swing state: all angles 0, `rates` (NumPy where concrete)."""
    if not traced(rates):
        return np.concatenate([np.zeros(model.n), np.asarray(rates, float)])
    return jnp.concatenate([jnp.zeros(model.n), rates])


def half_stride(model: Chain, gait: Gait, params, integ: ph.Integrator) -> HalfStride:
    """Integrate from the symmetric mid-swing state (all angles 0) to the section.

    `params` = (rates..., theta_rel in rad for ricochet).
    """
    n = model.n
    rates = params[:n]
    y = initial_state(model, rates)
    t = jnp.asarray(0.0)
    if gait.ricochet:
        if gait.release_on == "rate":
            t_rel, y_rel, ok_rel = _release_by_rate(model, gait, y, params[n], integ)
        else:
            t_rel, y_rel, ok_rel, _ = ph.run_to_event(
                model, False, y, t, ph.cond_release, True, integ, extra=params[n]
            )
        yf = model.release(y_rel)
        t_sec, y_sec, ok_sec, _ = ph.run_to_event(
            model, True, yf, t_rel, ph.cond_apex, False, integ
        )
    else:
        use_rate = continuous_section_uses_rate(model)
        cond = ph.cond_rate1 if use_rate else ph.cond_shoulder_vy_pinned
        s0 = jnp.where(rates[0] < 0, -1.0, 1.0) if use_rate else jnp.asarray(1.0)
        ok_sec = jnp.asarray(True)
        for c in range(gait.crossing):
            sign = s0 * (-1.0) ** c
            t, y, ok, _ = ph.run_to_event(model, False, y, t, cond, False, integ, extra=sign)
            ok_sec = ok_sec & ok
        t_rel, y_rel, ok_rel = t, y, jnp.asarray(True)
        t_sec, y_sec = t, y
    status = RESULTS.where(
        ok_rel, RESULTS.where(ok_sec, RESULTS.successful, RESULTS.no_section), RESULTS.no_release
    )
    return HalfStride(t_rel, y_rel, t_sec, y_sec, status)


def _cond_rate_release(t, y, args, **kwargs):
    """sign * theta_1 rate - epsilon: zero (downcrossing) when the support arm's rate has
    fallen to epsilon (release by rate)."""
    model, (sign, eps) = args
    return sign * y[model.n] - eps


def _release_by_rate(model: Chain, gait: Gait, y, eps, integ: ph.Integrator):
    """(t, y, reached) at the release by rate: after `crossing` - 1 zeros of the theta_1 rate,
    the moment its magnitude falls to eps (before the next zero)."""
    s0 = jnp.where(y[model.n] < 0, -1.0, 1.0)
    t, ok = jnp.asarray(0.0), jnp.asarray(True)
    for c in range(gait.crossing - 1):
        t, y, reached, _ = ph.run_to_event(
            model, False, y, t, ph.cond_rate1, False, integ, extra=s0 * (-1.0) ** c
        )
        ok = ok & reached
    sign = s0 * (-1.0) ** (gait.crossing - 1)
    t, y, reached, _ = ph.run_to_event(
        model, False, y, t, _cond_rate_release, False, integ, extra=(sign, eps)
    )
    return t, y, ok & reached


def section_residual(model: Chain, gait: Gait, y_section):
    """Fix(S o M) conditions at the section state."""
    n = model.n
    if gait.ricochet:
        theta, dtheta = y_section[2 : n + 2], y_section[n + 4 :]
    else:
        theta, dtheta = y_section[:n], y_section[n:]
    return fix_conditions(model, theta, dtheta)


def residual(model: Chain, gait: Gait, params, integ: ph.Integrator):
    """The shooting residual and the half stride it came from.

    Arguments:
        model: the chain (or its name).
        gait: the gait (or its name).
        params: (rates..., theta_rel in rad for ricochet): `gait.n_params(model)` entries.
        integ: the integrator settings.

    Returns:
        (residual, HalfStride): the symmetry conditions at the section
        (`condition_labels(model)`), NaN wherever the half stride's event was not reached
        (`HalfStride.status` says which), so that no root finder can converge on it.

    Raises:
        ValueError: (when traced) `params` of the wrong length.
    """
    if isinstance(model, str) or isinstance(gait, str):
        model, gait = as_model(model), gait if isinstance(gait, Gait) else as_gait(gait)
    want = gait.n_params(model)
    if jnp.shape(params) != (want,):
        what = " and the release angle theta_rel in radians" if gait.ricochet else ""
        raise ValueError(
            f"{model.name} {gait.kind}: params must be {want} numbers (the {model.n} rates"
            f"{what}), got shape {jnp.shape(params)}"
        )
    hs = half_stride(model, gait, params, integ)
    res = section_residual(model, gait, hs.y_section)
    return jnp.where(hs.status == RESULTS.successful, res, jnp.nan), hs


@jit
def shooting_residual(model: Chain, gait: Gait, params, integ: ph.Integrator = ph.Integrator()):
    """The shooting residual, compiled (see `residual`).

    Arguments:
        model: the chain (or its name).
        gait: the gait (or its name).
        params: (rates..., theta_rel in rad for ricochet).
        integ: the integrator settings.

    Returns:
        (residual, HalfStride), as `residual`.
    """
    return residual(model, gait, params, integ)
