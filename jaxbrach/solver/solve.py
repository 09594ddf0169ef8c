"""Newton on the shooting residual, with exact autodiff Jacobians (optimistix)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx

from ..gait.shooting import STATUS_NO_RELEASE, STATUS_NO_SECTION, Gait, HalfStride, residual
from ..gait.symmetry import condition_labels, n_conditions
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..model.chain import Chain


class RESULTS(eqx.Enumeration):
    """Result codes of a solve; each value says how to fix things."""

    successful = "converged"
    newton_failed = (
        "Newton did not converge within max_steps: start from a closer guess (for instance one "
        "found by `jaxbrach search`) or raise max_steps."
    )
    no_release = (
        "The swing never reached the release angle: use larger rates or a smaller release angle."
    )
    no_section = (
        "The section event (the crossing, or the flight apex) was not reached before t_max: "
        "check the crossing number and the guess, or raise Integrator.t_max."
    )
    nonfinite = "The guess or the residual is not finite (NaN or inf): give finite rates."
    out_of_range = (
        "The iterate left the physical range (|rates| above Newton.rate_bound): start from a "
        "closer guess."
    )
    residual_too_large = (
        "Newton stopped with a residual above Newton.residual_tol: the root may be singular or "
        "the integrator tolerances too loose."
    )


class Newton(eqx.Module):
    """Newton settings.

    Arguments:
        rtol, atol: optimistix Newton tolerances (step and residual), set above the
            integrator's noise floor.
        max_steps: Newton iteration cap.
        residual_tol: a root is accepted when max |residual| <= this (SI units).
        rate_bound: iterates with any |rate| above this (1/s) are out of range.
        method: "chord" (the Jacobian of the first iterate is reused: one Jacobian per solve,
            ~2x faster from a good guess) or "newton" (a fresh Jacobian every step).  `solve`
            falls back to "newton" when "chord" does not converge.
    """

    rtol: float = 1e-11
    atol: float = 1e-11
    max_steps: int = eqx.field(static=True, default=40)
    residual_tol: float = 1e-10
    rate_bound: float = 200.0
    method: str = eqx.field(static=True, default="chord")

    def __check_init__(self):
        if self.method not in ("chord", "newton"):
            raise ValueError(f"method must be 'chord' or 'newton', got {self.method!r}")


class Solution(eqx.Module):
    """A solved (or failed) symmetric gait.

    Fields:
        params: (rates..., theta_rel in rad for ricochet), the full parameter vector.
        residual: the symmetry conditions at the section.
        residual_max: max |residual|.
        iterations: Newton steps taken.
        result: a `RESULTS` item.
        half: the half stride (release and section times and states).
    """

    params: jnp.ndarray
    residual: jnp.ndarray
    residual_max: jnp.ndarray
    iterations: jnp.ndarray
    result: RESULTS
    half: HalfStride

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


def result_name(result) -> str:
    """Name of a (concrete) RESULTS item."""
    for name in (
        "successful",
        "newton_failed",
        "no_release",
        "no_section",
        "nonfinite",
        "out_of_range",
        "residual_too_large",
    ):
        if bool(result == getattr(RESULTS, name)):
            return name
    raise ValueError(f"not a RESULTS item: {result!r}")


def check_unknowns(model: Chain, gait: Gait, free: Sequence[bool]) -> None:
    """Refuse a non-square system, saying what to fix."""
    n_free = int(sum(free))
    n_cond = n_conditions(model)
    if n_free == n_cond:
        return
    labels = ", ".join(condition_labels(model)) or "none"
    names = [f"rate {i + 1}" for i in range(model.n)] + (["release"] if gait.ricochet else [])
    free_names = [nm for nm, f in zip(names, free) if f]
    if n_free > n_cond:
        hint = (
            f"the solutions form a {n_free - n_cond}-parameter family: fix "
            f"{n_free - n_cond} more unknown(s) (--fix-rate I=VALUE"
            + (", or --release DEG" if gait.ricochet else "")
            + ")"
        )
    else:
        hint = f"free {n_cond - n_free} more unknown(s) (fewer --fix-rate)"
    raise ValueError(
        f"{model.name} {gait.kind}: {n_free} free unknown(s) ({', '.join(free_names) or 'none'}) "
        f"but {n_cond} condition(s) ({labels}); {hint}"
    )


def _classify(model, p, res, hs, optx_ok, newton: Newton):
    finite = jnp.all(jnp.isfinite(p)) & jnp.all(jnp.isfinite(res))
    rmax = jnp.max(jnp.abs(res)) if res.size else jnp.asarray(0.0)
    in_range = jnp.all(jnp.abs(p[: model.n]) <= newton.rate_bound)
    r = RESULTS.successful
    r = RESULTS.where(rmax <= newton.residual_tol, r, RESULTS.residual_too_large)
    r = RESULTS.where(optx_ok | (rmax <= newton.residual_tol), r, RESULTS.newton_failed)
    r = RESULTS.where(in_range, r, RESULTS.out_of_range)
    r = RESULTS.where(hs.status == STATUS_NO_SECTION, RESULTS.no_section, r)
    r = RESULTS.where(hs.status == STATUS_NO_RELEASE, RESULTS.no_release, r)
    r = RESULTS.where(finite, r, RESULTS.nonfinite)
    return r, jnp.where(finite, rmax, jnp.inf)


@jit
def _solve(model: Chain, gait: Gait, p0, free: tuple[bool, ...], newton: Newton, integ: Integrator):
    idx = np.flatnonzero(np.asarray(free))

    def full(z):
        return p0.at[idx].set(z)

    def fn(z, _):
        p = full(z)
        res, _hs = residual(model, gait, p, integ)
        # An iterate out of the box stops the solve at once: a zero residual there makes the
        # (least-squares) step zero, and the classification below reports `out_of_range`.
        # This spares integrating ever faster swings for the rest of max_steps.
        inside = jnp.all(jnp.abs(p[: model.n]) <= newton.rate_bound)
        # Keep Newton's linear algebra finite; a non-finite guess is reported below.
        return jnp.where(inside, jnp.where(jnp.isfinite(res), res, 1e6), 0.0)

    if idx.size:
        # SVD: a tiny system, and a singular Jacobian (out of the box) gives a zero step
        solver = (optx.Chord if newton.method == "chord" else optx.Newton)(
            rtol=newton.rtol, atol=newton.atol, linear_solver=lx.SVD()
        )
        sol = optx.root_find(
            fn,
            solver,
            p0[idx],
            max_steps=newton.max_steps,
            throw=False,
        )
        p = full(sol.value)
        optx_ok = sol.result == optx.RESULTS.successful
        steps = sol.stats["num_steps"]
    else:
        p, optx_ok, steps = p0, jnp.asarray(True), jnp.asarray(0)
    res, hs = residual(model, gait, p, integ)
    result, rmax = _classify(model, p, res, hs, optx_ok, newton)
    return Solution(p, res, rmax, steps, result, hs)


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
    sol = _solve(model, gait, p0, free, newton, integrator)
    if newton.method == "chord" and not bool(sol.converged):
        retry = _solve(
            model, gait, p0, free, dataclasses.replace(newton, method="newton"), integrator
        )
        if bool(retry.converged) or float(retry.residual_max) < float(sol.residual_max):
            sol = retry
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
