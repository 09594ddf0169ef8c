"""Solve one gait: the Newton core on the shooting problem, with exact autodiff Jacobians."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.angles import warn_radians_in_degrees_slot
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.problem import ShootingProblem, unknowns_from_mask
from ..gait.shooting import residual
from ..hybrid.phases import Integrator
from ..infra.arrays import host_stack, traced
from ..infra.jit import jit, reverse_mode_traced
from ..model.chain import Chain
from .newton import Newton, newton_solve
from .results import RESULTS, result_name
from .solution import Solution

__all__ = ["RESULTS", "Newton", "Solution", "solve", "solve_problem", "result_name"]


def check_unknowns(model: Chain, gait: Gait, free: Sequence[bool]) -> None:
    """Refuse a non-square system (a mask over (rates..., release)), saying what to fix."""
    ShootingProblem(model, gait, unknowns_from_mask(model, gait, free)).check_square()


@jit(store="solve")
def solve_problem(
    problem: ShootingProblem, u0, point, newton: Newton = Newton(), integ: Integrator = Integrator()
) -> Solution:
    """The Newton core on a square `ShootingProblem` from the unknowns u0, the other entries
    of the gait's point held: pure JAX, so `jax.vmap` over u0 (and point) solves a batch.

    Arguments:
        problem: a square `ShootingProblem`.
        u0: (k,) initial values of the problem's unknowns (`problem.pack(point)`).
        point: the gait's point (rates..., theta_rel in rad) holding the other entries.
        newton: the Newton settings.
        integ: the integrator settings.

    Returns:
        A `Solution` (its `params` the full point; its model and gait not filled in: use
        `jaxbrach.solution_report(model, gait, sol)`).
    """
    out = newton_solve(problem, u0, point, newton, integ)
    return Solution(
        out.point, out.residual, out.residual_max, out.steps, out.result, out.half, out.value
    )


def solve(
    model: Chain | str,
    gait: Gait | str,
    rates: Sequence[float],
    *,
    release_deg: float | None = None,
    fix_rates: Sequence[int] = (),
    free_release: bool = False,
    newton: Newton = Newton(),
    integrator: Integrator = Integrator(),
    throw: bool = False,
) -> Solution:
    """Find a symmetric collisionless gait by Newton from a guess of the mid-swing rates.

    Works under `jax.jit`, `jax.vmap` (over rates, the release angle or model parameters)
    and `jax.jacfwd` (the derivative of the solved rates with respect to a model parameter
    is the implicit-function derivative; `jaxbrach.sensitivity` gives it by name).  Reverse
    mode (`jax.grad`) does not go through the Newton loop: use `jax.jacfwd`.

    Arguments:
        model: the chain (e.g. `jaxbrach.five_link()`) or its name ("five-link").
        gait: `Gait("ricochet")`, `Gait("continuous", crossing=k)` or the gait name.
        rates: guess of the rates theta_dot_1..n (1/s) at the mid-swing state (all angles 0).
        release_deg: ricochet release angle theta_rel (degrees, in (0, 180)); held fixed
            unless `free_release`.
        fix_rates: 0-based indices of rates held at their guess value.
        free_release: solve for the release angle too (then fix a rate instead).
        newton, integrator: solver settings.
        throw: raise `RuntimeError` if the solve did not converge.

    Returns:
        A `Solution` that knows its model and gait (`print(sol)` shows it).

    Raises:
        ValueError: bad input (wrong number of rates, non-finite values, release out of
            range, a non-square system), each saying what to pass instead.
    """
    model, gait = as_model(model), as_gait(gait)
    if reverse_mode_traced(model, rates, release_deg):
        raise ValueError(
            "jaxbrach.solve cannot be differentiated in reverse mode (jax.grad, jax.vjp): its "
            "Newton loop is a lax.while_loop. Use jax.jacfwd (or jax.jvp) of solve, or "
            "jaxbrach.sensitivity(model, gait, sol, names) for derivatives with respect to named "
            "parameters"
        )
    p0, free = make_params(model, gait, rates, release_deg, fix_rates, free_release)
    anon = model.anonymous()
    unknowns = unknowns_from_mask(anon, gait, free)
    # the compliance is held: one elbow form compiled (`Chain.with_known_compliance`)
    problem = ShootingProblem(anon.with_known_compliance(unknowns), gait, unknowns)
    sol = solve_problem(problem, problem.pack(p0), p0, newton, integrator)
    sol = dataclasses.replace(sol, model=model, gait=gait)
    if throw:
        if traced(sol.params):
            raise ValueError(
                "throw=True needs concrete values: under jax.jit/vmap/jacfwd check "
                "sol.converged (or sol.result) after the transformation instead"
            )
        if not bool(sol.converged):
            raise RuntimeError(RESULTS[sol.result])
    return sol


def make_params(model, gait, rates, release_deg, fix_rates=(), free_release=False):
    """Validate user input and build (p0, free mask).  Traced rates or release angles (under
    jit/vmap/jacfwd) are checked for their shape only."""
    rates = _check_rates(model, rates)
    free = [True] * model.n
    for i in fix_rates:
        if not (isinstance(i, int | np.integer) and 0 <= i < model.n):
            raise ValueError(
                f"fix_rates={list(fix_rates)}: indices are 0-based, {model.name} has rates "
                f"0..{model.n - 1} ({', '.join(model.link_names)}); got {i!r}"
            )
        free[int(i)] = False
    p = list(rates) if not traced(rates) else [rates[i] for i in range(model.n)]
    if gait.ricochet:
        p.append(_release_rad(release_deg))
        free.append(bool(free_release))
    elif release_deg is not None:
        raise ValueError(
            "release_deg= applies to the ricochet gait only: drop it, or pass gait='ricochet'"
        )
    check_unknowns(model, gait, free)
    return host_stack(p), tuple(free)


def _check_rates(model: Chain, rates):
    """The rates as floats (or a traced (n,) array), checked."""
    if traced(rates):
        rates = jnp.asarray(rates, float)
        if rates.shape != (model.n,):
            raise ValueError(
                f"{model.name} needs {model.n} rates ({', '.join(model.link_names)}), got an "
                f"array of shape {rates.shape}"
            )
        return rates
    arr = np.asarray(rates, dtype=object)
    if arr.ndim != 1 or len(arr) != model.n:
        raise ValueError(
            f"{model.name} needs {model.n} rates ({', '.join(model.link_names)}) as a flat "
            f"sequence of numbers, got {np.shape(arr) if arr.ndim != 1 else len(arr)}"
            + (" (one guess at a time: use jaxbrach.search for many)" if arr.ndim > 1 else "")
        )
    try:
        out = [float(r) for r in arr]
    except (TypeError, ValueError):
        raise ValueError(f"rates must be numbers, got {list(arr)}") from None
    if not all(math.isfinite(r) for r in out):
        raise ValueError(f"rates must be finite numbers, got {out}")
    return out


def _release_rad(release_deg):
    """theta_rel in radians from release_deg, checked (concrete values only)."""
    if release_deg is None:
        raise ValueError(
            "the ricochet gait needs a release angle: pass release_deg= (degrees, 0 < "
            "release_deg < 180; the publication's three-link gait has release_deg=20)"
        )
    if traced(release_deg):
        return jnp.deg2rad(jnp.asarray(release_deg, float))
    try:
        deg = float(release_deg)
    except (TypeError, ValueError):
        raise ValueError(f"release_deg must be a number of degrees, got {release_deg!r}") from None
    if not (math.isfinite(deg) and 0.0 < deg < 180.0):
        raise ValueError(f"release_deg must be in (0, 180) degrees, got {release_deg}")
    warn_radians_in_degrees_slot(deg, "release_deg", stacklevel=5)
    return math.radians(deg)


def solve_point(model: Chain, gait: Gait, point, integrator: Integrator | None = None) -> Solution:
    """`solve` from a gait's point (rates..., then for ricochet the release in rad): the
    Newton polish of a point another computation reached (a homotopy's final gait), as a
    `Solution` that knows its model and gait."""
    n = model.n
    release = math.degrees(point[n]) if gait.ricochet else None
    kw = {} if integrator is None else {"integrator": integrator}
    return solve(model, gait, list(np.asarray(point[:n], float)), release_deg=release, **kw)


def jacobian(model, gait, params, integ: Integrator = Integrator(), mode: str = "fwd"):
    """d(residual)/d(params) by autodiff.

    Arguments:
        model, gait: the model and gait (objects or names).
        params: (rates..., theta_rel in rad for ricochet).
        integ: integrator settings; for mode "rev" its adjoint is switched to
            `diffrax.RecursiveCheckpointAdjoint` (the forward-mode default cannot reverse).
        mode: "fwd" (`jax.jacfwd`, the default and faster here) or "rev" (`jax.jacrev`).

    Returns:
        The (conditions, params) Jacobian.

    Raises:
        ValueError: an unknown mode, or params of the wrong length.
    """
    model, gait = as_model(model), as_gait(gait)
    if mode not in ("fwd", "rev"):
        raise ValueError(f"mode must be 'fwd' or 'rev', got {mode!r}")
    import diffrax

    if mode == "rev" and isinstance(integ.diffrax_adjoint(), diffrax.ForwardMode):
        integ = dataclasses.replace(integ, adjoint=diffrax.RecursiveCheckpointAdjoint())

    def f(p):
        return residual(model, gait, p, integ)[0]

    return (jax.jacfwd if mode == "fwd" else jax.jacrev)(f)(jnp.asarray(params, float))
