"""Solve one gait: the Newton core on the shooting problem, with exact autodiff Jacobians."""

from __future__ import annotations

import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp

from ..gait.problem import ShootingProblem, unknowns_from_mask
from ..gait.shooting import Gait, HalfStride, residual
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..model.chain import Chain
from .newton import Newton, newton_solve
from .results import RESULTS, result_name

__all__ = ["RESULTS", "Newton", "Solution", "solve", "solve_problem", "result_name"]


class Solution(eqx.Module):
    """A solved (or failed) symmetric gait.

    Fields:
        params: (rates..., theta_rel in rad for ricochet), the full parameter vector.
        residual: the symmetry conditions at the section.
        residual_max: max |residual|.
        iterations: Newton steps taken.
        result: a `RESULTS` item.
        half: the half stride (release and section times and states).
        value: the solved unknowns, in the problem's order (for named-parameter unknowns:
            their solved values; `params` holds the rates and release only).
    """

    params: jnp.ndarray
    residual: jnp.ndarray
    residual_max: jnp.ndarray
    iterations: jnp.ndarray
    result: RESULTS
    half: HalfStride
    value: jnp.ndarray

    @property
    def converged(self):
        return self.result == RESULTS.successful

    @property
    def result_name(self) -> str:
        """The result code's name ("successful", "newton_failed", ...)."""
        return result_name(self.result)

    @property
    def message(self) -> str:
        """What the result code says (and how to fix it)."""
        return RESULTS[self.result]


def check_unknowns(model: Chain, gait: Gait, free: Sequence[bool]) -> None:
    """Refuse a non-square system (a mask over (rates..., release)), saying what to fix."""
    ShootingProblem(model, gait, unknowns_from_mask(model, gait, free)).check_square()


@jit
def solve_problem(
    problem: ShootingProblem, u0, point, newton: Newton = Newton(), integ: Integrator = Integrator()
) -> Solution:
    """The Newton core on a square `ShootingProblem` from the unknowns u0, the other entries
    of the gait's point held: pure JAX, so `jax.vmap` over u0 (and point) solves a batch.
    `Solution.params` is the full point (rates..., theta_rel)."""
    out = newton_solve(problem, u0, point, newton, integ)
    return Solution(
        out.point, out.residual, out.residual_max, out.steps, out.result, out.half, out.value
    )


def solve(
    model: Chain,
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

    Arguments:
        model: the chain (e.g. `jaxbrach.five_link()`).
        gait: `Gait("ricochet")`, `Gait("continuous", crossing=k)` or the gait name.
        rates: guess of the rates theta_dot_1..n (1/s) at the mid-swing state (all angles 0).
        release_deg: ricochet release angle theta_rel (degrees, in (0, 180)); held fixed
            unless `free_release`.
        fix_rates: 0-based indices of rates held at their guess value.
        free_release: solve for the release angle too (then fix a rate instead).
        newton, integrator: solver settings.
        throw: raise `RuntimeError` if the solve did not converge.

    Returns:
        A `Solution`.

    Raises:
        ValueError: bad input (wrong number of rates, non-finite values, release out of
            range, a non-square system).
    """
    gait = Gait(gait) if isinstance(gait, str) else gait
    p0, free = make_params(model, gait, rates, release_deg, fix_rates, free_release)
    anon = model.anonymous()
    unknowns = unknowns_from_mask(anon, gait, free)
    # the compliance is held: one elbow form compiled (`Chain.with_known_compliance`)
    problem = ShootingProblem(anon.with_known_compliance(unknowns), gait, unknowns)
    sol = solve_problem(problem, problem.pack(p0), p0, newton, integrator)
    if throw and not bool(sol.converged):
        raise RuntimeError(RESULTS[sol.result])
    return sol


def make_params(model, gait, rates, release_deg, fix_rates=(), free_release=False):
    """Validate user input and build (p0, free mask)."""
    rates = [float(r) for r in rates]
    if len(rates) != model.n:
        raise ValueError(
            f"{model.name} needs {model.n} rates ({', '.join(model.link_names)}), got {len(rates)}"
        )
    if not all(math.isfinite(r) for r in rates):
        raise ValueError(f"rates must be finite numbers, got {rates}")
    free = [True] * model.n
    for i in fix_rates:
        if not 0 <= i < model.n:
            raise ValueError(f"rate index {i + 1} out of range 1..{model.n}")
        free[i] = False
    p = list(rates)
    if gait.ricochet:
        if release_deg is None:
            raise ValueError("the ricochet gait needs a release angle (--release DEG)")
        if not (math.isfinite(release_deg) and 0.0 < release_deg < 180.0):
            raise ValueError(f"release angle must be in (0, 180) degrees, got {release_deg}")
        p.append(math.radians(release_deg))
        free.append(bool(free_release))
    elif release_deg is not None:
        raise ValueError("--release applies to the ricochet gait only")
    check_unknowns(model, gait, free)
    return jnp.asarray(p, dtype=float), tuple(free)


def jacobian(model, gait, params, integ: Integrator = Integrator(), mode: str = "fwd"):
    """d(residual)/d(params) by autodiff (mode "fwd" or "rev")."""

    def f(p):
        return residual(model, gait, p, integ)[0]

    return (jax.jacfwd if mode == "fwd" else jax.jacrev)(f)(jnp.asarray(params, float))
