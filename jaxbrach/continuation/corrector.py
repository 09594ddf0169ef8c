"""One continuation step as one compiled program: the Newton core on the k conditions plus
one linear equation (pseudo-arclength or natural parameter), then the tangent there.

Coordinates: the problem's unknowns x (k + 1: the free rates and release, then the
continuation parameter last) in their own units; the step works in scaled ones,
z = x / scale, with the weighted inner product of BifurcationKit,
<a, b>_w = theta/N sum_state a_i b_i + (1 - theta) a_p b_p, so that rates and parameters
of very different sizes share one arclength.

The tangent tau at a point is the null vector of J_z = dF/dz (c x (c + 1)), found from the
bordered system [J_z; (w tau_ref)^T] tau = [0; 1] with the previous tangent tau_ref (so it
keeps its orientation from step to step), then w-normalised.  The sign of
det [J_z; (w tau)^T] changes at a branch point (and not at a fold, where only tau's
parameter component changes sign).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import lineax as lx
import numpy as np
from jaxtyping import Array, Float, Int

from ..gait.problem import RELEASE, ShootingProblem
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..solver.newton import Linear, Newton, newton_solve
from ..solver.results import RESULTS

CORRECTOR = Newton(
    method="newton", rtol=float("inf"), atol=float("inf"), residual_tol=1e-10, max_steps=12
)
"""The corrector: full Newton (a fresh Jacobian each step, which the tangent reuses), a point
accepted once max |residual| <= 1e-10."""


def unit_scales(problem: ShootingProblem, x0: np.ndarray, to: float | None) -> np.ndarray:
    """Units of the unknowns: the rms of the rates (>= 1/s), 0.5 rad for the release, and
    for a named parameter its size or the distance to the target."""
    n_rates = sum(u.startswith("rate:") for u in problem.unknowns)
    rates = np.asarray([x0[i] for i, u in enumerate(problem.unknowns) if u.startswith("rate:")])
    r = max(float(np.sqrt(np.mean(rates**2))) if n_rates else 1.0, 1.0)
    out = []
    for i, u in enumerate(problem.unknowns):
        if u.startswith("rate:"):
            out.append(r)
        elif u == RELEASE:
            out.append(0.5)
        else:
            span = abs(to - x0[i]) if (to is not None and i == len(x0) - 1) else 0.0
            out.append(max(abs(float(x0[i])), span, 1e-3))
    return np.asarray(out)


class Metric(eqx.Module):
    """The scaled, weighted inner product of the continuation (see the module docstring)."""

    scale: Float[Array, " K"]  # units of each unknown
    weight: Float[Array, " K"]  # theta/N for the state unknowns, 1 - theta for the parameter

    @staticmethod
    def make(scale, theta: float = 0.5) -> Metric:
        scale = jnp.asarray(scale, float)
        n = scale.shape[0] - 1
        w = jnp.concatenate([jnp.full(n, theta / max(n, 1)), jnp.asarray([1.0 - theta])])
        return Metric(scale, w)

    def dot(self, a, b):
        return jnp.sum(self.weight * a * b)

    def normalise(self, tau):
        return tau / jnp.sqrt(self.dot(tau, tau))


class Step(eqx.Module):
    """What one corrector call returns (arrays)."""

    x: Float[Array, " K"]  # the corrected unknowns
    point: Float[Array, " P"]  # the gait's point (rates..., release) there
    residual_max: Float[Array, ""]
    steps: Int[Array, ""]
    result: RESULTS
    tau: Float[Array, " K"]  # the tangent there (scaled units, w-normalised)
    cos_turn: Float[Array, ""]  # <tau, tau_ref>_w: the cosine of the tangent's turn
    det: Float[Array, ""]  # det [J_z; (w tau)^T]: changes sign at a branch point
    J_z: Float[Array, "c K"]  # dF/dz there (branch switching takes its 2-d kernel)
    t_release: Float[Array, ""]
    t_section: Float[Array, ""]
    release_rate: Float[Array, ""]  # theta_1 rate at release (ricochet; 0 at zero flight)
    stride_length: Float[Array, ""]  # 2 x_shoulder at the section (a Fix(S o M) state)


def tangent(J_z, tau_ref, metric: Metric):
    """(tau, det, ok): the w-normalised null vector of J_z oriented by tau_ref."""
    K = J_z.shape[1]
    border = jnp.concatenate([J_z, (metric.weight * tau_ref)[None, :]], axis=0)
    rhs = jnp.zeros(K).at[-1].set(1.0)
    sol = lx.linear_solve(lx.MatrixLinearOperator(border), rhs, lx.LU(), throw=False)
    tau = metric.normalise(sol.value)
    ok = (sol.result == lx.RESULTS.successful) & jnp.all(jnp.isfinite(tau))
    bordered = jnp.concatenate([J_z, (metric.weight * tau)[None, :]], axis=0)
    return tau, jnp.linalg.det(bordered), ok


def correct_one(
    problem: ShootingProblem,
    x_pred,
    a,
    b,
    tau_ref,
    point,
    metric: Metric,
    newton: Newton = CORRECTOR,
    integ: Integrator = Integrator(),
) -> Step:
    """Newton from x_pred on F(x) = 0 and <a, x> = b, then the tangent at the root.

    `a`, `b` give the extra equation in unscaled x: pseudo-arclength
    a = w tau / scale, b = <a, x_prev> + ds; natural parameter a = e_p, b = the value.
    The problem must have one unknown more than conditions (the parameter last).
    """
    out = newton_solve(problem, x_pred, point, newton, integ, linear=Linear(a[None, :], b[None]))
    J_z = out.jacobian * metric.scale[None, :]
    tau, det, ok = tangent(J_z, tau_ref, metric)
    result = RESULTS.where(
        (out.result == RESULTS.successful) & ~ok, RESULTS.singular_jacobian, out.result
    )
    return Step(
        out.value,
        out.point,
        out.residual_max,
        out.steps,
        result,
        tau,
        metric.dot(tau, tau_ref),
        det,
        J_z,
        out.half.t_release,
        out.half.t_section,
        out.half.y_release[problem.model.n],
        _stride_length(problem, out),
    )


def _stride_length(problem: ShootingProblem, out) -> Float[Array, ""]:
    """The handhold spacing: at the section the state is S o M symmetric, mirror-symmetric
    about the shoulder's vertical, so the new handhold is at twice the shoulder's x."""
    if problem.gait.ricochet:
        return 2.0 * out.half.y_section[0]
    model, _ = problem.place(out.value, out.point)
    return 2.0 * model.shoulder(out.half.y_section)[0][0]


correct = jit(correct_one, store="continuation-step")
"""`correct_one`, compiled (one program per problem shape, reused for every step)."""
