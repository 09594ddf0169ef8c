"""Newton for the whole-stride systems (`whole_stride`): damped Gauss-Newton
(Levenberg-Marquardt) on optimistix, jittable and vmappable.

The whole-stride systems are not square (continuous contact, or ricochet at a held release
angle: one equation more than unknowns beyond the implied energy equation) or square with a
rank-deficient Jacobian along the symmetric ricochet families.  The Newton core of
`solver/newton.py` solves square `ShootingProblem`s with an LU step; here the iteration is
`optimistix.least_squares` with a Gauss-Newton solver (`optx.AbstractGaussNewton`) whose
descent is optimistix's damped Newton step (`optx.DampedNewtonDescent`: the least-squares
step on [J; sqrt(lambda) I] by lineax's QR, no normal equations) and whose search is its
classical trust region (`optx.ClassicalTrustRegion`).  Two things are set here:

- the damping in Marquardt's scaling: the step minimises |J dz - r|^2 + mu |D dz|^2 with
  D = diag(column norms of J) (optimistix's descent on J D^-1, dz = D^-1 du), and
  mu = `LevenbergMarquardt.damping` / (the trust region's step size), at least
  `damping_min` (so the step stays defined where J loses rank);
- the stop (`optx`'s own is the Cauchy test alone): a root needs max |r| <= residual_tol
  and then a settled iterate (the Cauchy test at rtol, atol, or a rejected step: the
  integration's noise floor), or the residual test alone (rtol or atol inf); the
  iteration has stalled once mu passes `damping_max`.

The trust region (`TRUST_REGION`) accepts a step that does not raise |r|^2, divides mu
by 3 after one that lowers it and multiplies it by 4 after a rejected one: far from a root
a short gradient-like step, near one Gauss-Newton, which on a zero-residual problem of full
column rank converges quadratically, and onto the solution family where the rank drops.
Each member runs its own loop (`throw=False`); failures are `RESULTS` codes, never NaNs:
an iterate off the valid range (`in_range`) or with a failed integration has a NaN
residual, which the trust region rejects.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import optimistix as optx
from jaxtyping import Array, Float, Int

from ..hybrid.phases import Integrator
from ..hybrid.results import RESULTS
from ..infra.jit import jit
from .shooting import WholeStride, residual, times


class LevenbergMarquardt(eqx.Module):
    """Settings of the damped Gauss-Newton iteration (mapped onto optimistix's: module
    docstring).

    Arguments:
        max_steps: iteration cap (each iteration one Jacobian, accepted or not).
        residual_tol: a root needs max |residual| <= this (SI units).
        rtol, atol: the iteration goes on past residual_tol until optimistix's Cauchy test
            passes (the last accepted step at most atol + rtol |z| and the residual's
            change at most atol + rtol |r|, max-norms: the digits settle) or a step is
            rejected (the integration's noise floor); inf: the residual test alone.
        rate_bound: iterates with any |rate| above this (1/s) are rejected.
        time_max: iterates with a phase longer than this (s) are rejected, as are those
            with a phase of zero or negative duration.
        damping: the initial mu (relative to Marquardt's scaling).
        damping_min: the smallest mu (Gauss-Newton near a root).
        damping_max: mu above this: the iteration has stalled (no step lowers |r|).
    """

    max_steps: int = eqx.field(static=True, default=40)
    residual_tol: float = 1e-10
    rtol: float = 1e-12
    atol: float = 1e-12
    rate_bound: float = 60.0
    time_max: float = 3.0
    damping: float = 1e-3
    damping_min: float = 1e-14
    damping_max: float = 1e10


class WholeStrideSolution(eqx.Module):
    """What `whole_stride_newton` returns (arrays; a batch under vmap).

    Attributes:
        value: the unknowns z at the end (the best iterate).
        residual: the residual there.
        residual_max: its max-abs (inf where it is not finite).
        steps: accepted steps.
        result: a `RESULTS` item (successful, newton_failed, out_of_range, not_finite).
    """

    value: Float[Array, " k"]
    residual: Float[Array, " c"]
    residual_max: Float[Array, ""]
    steps: Int[Array, ""]
    result: RESULTS

    @property
    def converged(self):
        return self.result == RESULTS.successful


def in_range(problem: WholeStride, z, lm: LevenbergMarquardt):
    """Whether z is physical: finite, rates within the bound, phase durations in (0, max].

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        lm: the settings (rate_bound, time_max).

    Returns:
        A bool array.
    """
    n = problem.model.n
    ts = times(problem, z)
    rates_ok = jnp.all(jnp.abs(z[n - 1 : 2 * n - 1]) <= lm.rate_bound)
    return jnp.all(jnp.isfinite(z)) & rates_ok & jnp.all((ts > 0) & (ts <= lm.time_max))


def _no_step_test(lm: LevenbergMarquardt):
    """The residual test alone (rtol or atol inf): the search, whose roots are polished."""
    return jnp.isinf(jnp.asarray(lm.rtol)) | jnp.isinf(jnp.asarray(lm.atol))


def _residual_fn(problem: WholeStride, lm: LevenbergMarquardt, integ: Integrator):
    """The residual as optimistix's fn(z, args): NaN off the valid range or where the
    integration failed (a rejected step).  Its JVP is J dz with J from one `jax.jacfwd`
    (`ForwardMode` adjoint): optimistix linearises fn, and the linearisation of a diffrax
    solve would run the integration again for every Jacobian-vector product."""

    def evaluate(z):
        J, r = jax.jacfwd(lambda u: (residual(problem, u, integ),) * 2, has_aux=True)(z)
        ok = in_range(problem, z, lm) & jnp.all(jnp.isfinite(r)) & jnp.all(jnp.isfinite(J))
        return jnp.where(ok, r, jnp.nan), jnp.where(ok, J, 0.0)

    @jax.custom_jvp
    def fn(z):
        return evaluate(z)[0]

    @fn.defjvp
    def _jvp(primals, tangents):
        r, J = evaluate(primals[0])
        return r, J @ tangents[0]

    return lambda z, args: fn(z)


class _MarquardtDescent(optx.AbstractDescent):
    """`optx.DampedNewtonDescent` in Marquardt's scaling (module docstring): the descent on
    J D^-1 at lambda = max(damping / step_size, damping_min), its step mapped back by D^-1."""

    damping: float
    damping_min: float
    damped: optx.DampedNewtonDescent = optx.DampedNewtonDescent(linear_solver=lx.QR())

    def init(self, y, f_info_struct):
        return self.damped.init(y, f_info_struct)

    def query(self, y, f_info, state):
        return self.damped.query(y, f_info, state)

    def step(self, step_size, state):
        f = state.f_info
        d = jnp.sqrt(jnp.sum(f.jac.as_matrix() ** 2, axis=0)) + 1e-300
        jac = f.jac @ lx.DiagonalLinearOperator(1.0 / d)
        scaled = eqx.tree_at(
            lambda s: s.f_info, state, optx.FunctionInfo.ResidualJac(f.residual, jac)
        )
        mu = jnp.maximum(self.damping / step_size, self.damping_min)
        du, result = self.damped.step(1.0 / mu, scaled)
        return du / d, result


TRUST_REGION = optx.ClassicalTrustRegion(
    high_cutoff=0.0, low_cutoff=0.0, high_constant=3.0, low_constant=0.25
)
"""The step-size rule: accept a step that does not raise |r|^2, mu / 3 after one that lowers
it, mu x 4 after a rejected one.  optimistix's defaults (accept at 1% of the predicted
reduction, mu / 3.5 only at 99%, else mu kept) took 20 steps where this takes 12 from a
perturbed three-link ricochet gait, and 1.5x the steps on the search's random guesses."""


def _quiet(**kwargs) -> None:
    del kwargs


class _WholeStrideGaussNewton(optx.AbstractGaussNewton):
    """optimistix's Gauss-Newton loop with `_MarquardtDescent`, its classical trust region
    and the stop of the module docstring (`terminate`)."""

    rtol: float
    atol: float
    residual_tol: float
    stall: float  # trust-region step sizes below this: mu above damping_max
    residual_only: bool
    descent: _MarquardtDescent
    search: optx.ClassicalTrustRegion = TRUST_REGION
    norm: Callable = optx.max_norm
    verbose: Callable = _quiet

    @classmethod
    def of(cls, lm: LevenbergMarquardt) -> _WholeStrideGaussNewton:
        return cls(
            rtol=lm.rtol,
            atol=lm.atol,
            residual_tol=lm.residual_tol,
            stall=lm.damping / lm.damping_max,
            residual_only=_no_step_test(lm),
            descent=_MarquardtDescent(lm.damping, lm.damping_min),
        )

    def terminate(self, fn, y, args, options, state, tags):
        # optimistix 0.1's state: f_info is the last accepted point's (y is the one before).
        r = state.f_info.residual
        root = jnp.max(jnp.abs(r)) <= self.residual_tol  # False where r is NaN
        rejected = state.num_steps_since_acceptance > 0
        settled = state.terminate | rejected | self.residual_only
        stuck = (state.search_state.step_size < self.stall) | ~jnp.all(jnp.isfinite(r))
        done = ~state.first_step & ((root & settled) | stuck)
        return done, state.result


def whole_stride_newton(
    problem: WholeStride,
    z0,
    lm: LevenbergMarquardt = LevenbergMarquardt(),
    integ: Integrator = Integrator(),
) -> WholeStrideSolution:
    """Damped Gauss-Newton on the whole-stride residual from z0 (uncompiled, for use inside
    the caller's own jit/vmap; `solve_whole_stride` and `solve_whole_stride_batch` compile it).

    Arguments:
        problem: the whole-stride problem.
        z0: (k,) initial unknowns (`whole_stride.unknown_labels`).
        lm: the iteration's settings.
        integ: the integrator settings (`ForwardMode` adjoint: the Jacobian is `jacfwd`).

    Returns:
        A `WholeStrideSolution`.
    """
    z0 = jnp.asarray(z0, float)
    sol = optx.least_squares(
        _residual_fn(problem, lm, integ),
        _WholeStrideGaussNewton.of(lm),
        z0,
        max_steps=lm.max_steps + 1,  # the first step evaluates z0
        throw=False,
    )
    # optimistix's own result (steps reached, a failed linear solve) is not used: a root is
    # one by its residual, and a start that is not finite is not run at all (f_info zeros)
    r = sol.state.f_info.residual
    finite = jnp.all(jnp.isfinite(r)) & (sol.stats["num_steps"] > 0)
    root = finite & (jnp.max(jnp.abs(r)) <= lm.residual_tol)
    first = RESULTS.where(in_range(problem, z0, lm), RESULTS.not_finite, RESULTS.out_of_range)
    code = RESULTS.where(
        root, RESULTS.successful, RESULTS.where(finite, RESULTS.newton_failed, first)
    )
    rmax = jnp.where(finite, jnp.max(jnp.abs(r)), jnp.inf)
    steps = jnp.maximum(sol.state.num_accepted_steps - 1, 0)
    return WholeStrideSolution(sol.value, jnp.where(finite, r, jnp.nan), rmax, steps, code)


@jit
def solve_whole_stride(
    problem: WholeStride,
    z0,
    lm: LevenbergMarquardt = LevenbergMarquardt(),
    integ: Integrator = Integrator(),
) -> WholeStrideSolution:
    """`whole_stride_newton`, compiled (one program per model structure and kind).

    Arguments:
        problem: the whole-stride problem.
        z0: (k,) initial unknowns.
        lm: the iteration's settings.
        integ: the integrator settings.

    Returns:
        A `WholeStrideSolution`.
    """
    return whole_stride_newton(problem, z0, lm, integ)


@jit
def solve_whole_stride_batch(
    problem: WholeStride,
    z0s,
    lm: LevenbergMarquardt = LevenbergMarquardt(),
    integ: Integrator = Integrator(),
) -> WholeStrideSolution:
    """`whole_stride_newton` over a batch of guesses (`jax.vmap`; every member stops with its
    own code, the batch runs to its slowest member).

    Arguments:
        problem: the whole-stride problem.
        z0s: (B, k) initial unknowns.
        lm: the iteration's settings.
        integ: the integrator settings.

    Returns:
        A `WholeStrideSolution` with a leading batch axis.
    """
    return jax.vmap(lambda z: whole_stride_newton(problem, z, lm, integ))(z0s)
