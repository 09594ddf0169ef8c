"""Newton for the whole-stride systems (`whole_stride`): damped Gauss-Newton
(Levenberg-Marquardt), pure JAX, jittable and vmappable.

The whole-stride systems are not square (continuous contact, or ricochet at a held release
angle: one equation more than unknowns beyond the implied energy equation) or square with a
rank-deficient Jacobian along the symmetric ricochet families.  The Newton core of
`solver/newton.py` solves square `ShootingProblem`s with an LU step; here each step is the
damped least-squares step

    min |J dz - r|^2 + mu |D dz|^2,   D = diag(column norms of J) (Marquardt's scaling),

solved as one least-squares problem on [J; sqrt(mu) D] (no normal equations).  mu shrinks
after a step that lowers |r| and grows after one that does not (the step is then retried
from the same point): far from a root it is a short gradient-like step, near one it is
Gauss-Newton, which on a zero-residual problem of full column rank converges
quadratically, and onto the solution family where the rank drops (the step's component
along J's null vector vanishes).  Each member runs its own `lax.while_loop`; failures are
`RESULTS` codes, never NaNs (a failed integration is a rejected step).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from ..gait.whole_stride import WholeStride, residual, times
from ..hybrid.phases import Integrator
from ..hybrid.results import RESULTS
from ..infra.jit import jit


class LevenbergMarquardt(eqx.Module):
    """Settings of the damped Gauss-Newton iteration.

    Arguments:
        max_steps: iteration cap (each iteration one Jacobian, accepted or not).
        residual_tol: a root needs max |residual| <= this (SI units).
        rtol, atol: the iteration goes on past residual_tol until a step is at most
            atol + rtol |z| (max-norm; the digits settle) or does not lower |r| (the
            integration's noise floor); inf: the residual test alone.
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


def _damped_step(J, r, mu):
    """The step dz minimising |J dz - r|^2 + mu |D dz|^2 (D: J's column norms)."""
    d = jnp.sqrt(jnp.sum(J**2, axis=0)) + 1e-300
    A = jnp.concatenate([J, jnp.sqrt(mu) * jnp.diag(d)], axis=0)
    b = jnp.concatenate([r, jnp.zeros(J.shape[1], r.dtype)])
    return jnp.linalg.lstsq(A, b)[0]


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

    def evaluate(z):
        J, r = jax.jacfwd(lambda u: (residual(problem, u, integ),) * 2, has_aux=True)(z)
        ok = in_range(problem, z, lm) & jnp.all(jnp.isfinite(r)) & jnp.all(jnp.isfinite(J))
        cost = jnp.where(ok, jnp.sum(jnp.where(ok, r, 0.0) ** 2), jnp.inf)
        return jnp.where(ok, r, jnp.nan), jnp.where(ok, J, 0.0), cost

    def done_and_code(r, cost, mu, k, small):
        root = jnp.max(jnp.abs(r)) <= lm.residual_tol
        stuck = (k >= lm.max_steps) | (mu > lm.damping_max) | ~jnp.isfinite(cost)
        return (root & small) | stuck, RESULTS.where(
            root, RESULTS.successful, RESULTS.newton_failed
        )

    def body(state):
        z, r, J, cost, mu, k, steps, _, _ = state
        dz = _damped_step(J, r, mu)
        r_t, J_t, cost_t = evaluate(z - dz)
        accept = cost_t < cost
        pick = lambda a, b: jnp.where(accept, a, b)  # noqa: E731
        z, r, J, cost = pick(z - dz, z), pick(r_t, r), pick(J_t, J), pick(cost_t, cost)
        mu = jnp.where(accept, jnp.maximum(mu / 3.0, lm.damping_min), mu * 4.0)
        small = jnp.all(jnp.abs(dz) <= lm.atol + lm.rtol * jnp.abs(z))
        settled = small | ~accept | _no_step_test(lm)  # below tol, a rejected step: noise
        done, code = done_and_code(r, cost, mu, k + 1, settled)
        return z, r, J, cost, mu, k + 1, steps + accept.astype(int), done, code

    r0, J0, cost0 = evaluate(z0)
    first = RESULTS.where(in_range(problem, z0, lm), RESULTS.not_finite, RESULTS.out_of_range)
    done0, code0 = done_and_code(r0, cost0, jnp.asarray(lm.damping), 0, _no_step_test(lm))
    code0 = RESULTS.where(jnp.isfinite(cost0), code0, first)
    init = (z0, r0, J0, cost0, jnp.asarray(lm.damping), 0, 0, done0, code0)
    z, r, _, cost, _, _, steps, _, code = jax.lax.while_loop(lambda s: ~s[7], body, init)
    rmax = jnp.where(jnp.isfinite(cost), jnp.max(jnp.abs(r)), jnp.inf)
    return WholeStrideSolution(z, r, rmax, jnp.asarray(steps), code)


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
