"""The one Newton core: pure JAX, jittable and vmappable, used by `solve` (one guess), the
search (batches) and next the continuation corrector.

Each call runs its own `lax.while_loop` and stops at the first of: converged, out of the
box, not finite, an event not reached, a singular Jacobian, the step cap -- so under `vmap`
(or `lax.map`) one bad member never spoils the others.  Failures are `RESULTS` items, not
residual values in disguise.  Inside the loop:

- the Jacobian is the exact forward-mode autodiff Jacobian of the shooting residual;
- "chord" reuses it while the residual contracts (|r_k| <= contraction |r_(k-1)|) and takes a
  fresh one otherwise (the chord -> full Newton fallback, inside the program); "newton"
  takes a fresh one every step;
- inexact Newton (optional `loose`): a step integrates at min(previous, 1e-3 |r_(k-1)|)
  clipped to [integrator.rtol, loose], so far from a root the integration is loose; a root
  is accepted only from a step at integrator.rtol.

The loop is an optimistix root find: `ShootingNewton` is an `optx.AbstractRootFinder`
(init / step / terminate / postprocess, its state an `eqx.Module`) and `newton_solve` runs it
by `optx.root_find(..., throw=False)` on `ShootingFn`, the shooting residual in optimistix's
form fn(y, args).  That same `ShootingFn` can be handed to optimistix's own root finders
(`optx.Newton`, `optx.Chord`, `optx.Dogleg`, ...).  Derivatives (`jax.jacfwd` of a solve)
go through the iterations (`ThroughIterations`, as a `lax.while_loop` always did), so every
output, the half stride included, carries its tangent.
"""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float, Int

from ..gait.problem import ShootingProblem
from ..gait.shooting import HalfStride
from ..hybrid.phases import Integrator
from ..model.parameters import in_range
from .results import RESULT_NAMES, RESULTS

INEXACT_FACTOR = 1e-3  # inexact Newton: step k integrates at tolerance ~1e-3 * |residual_{k-1}|


class Newton(eqx.Module):
    """Newton settings.

    Arguments:
        rtol, atol: a root is accepted once the step that reached it was at most
            atol + rtol |u| (max-norm), besides the residual test; inf: residual test only
            (the search, whose roots are polished afterwards).
        max_steps: Newton iteration cap.
        residual_tol: a root needs max |residual| <= this (SI units).
        rate_bound: iterates with any |rate| above this (1/s) are out of range.
        method: "chord" (reuse the Jacobian while the residual contracts; a fresh one when
            it does not: ~2x faster from a good guess) or "newton" (fresh every step).
        contraction: chord: a fresh Jacobian after a step that shrank |residual| by less
            than this factor.
    """

    rtol: float = 1e-11
    atol: float = 1e-11
    max_steps: int = eqx.field(static=True, default=40)
    residual_tol: float = 1e-10
    rate_bound: float = 200.0
    method: str = eqx.field(static=True, default="chord")
    contraction: float = 0.5

    def __check_init__(self):
        if self.method not in ("chord", "newton"):
            raise ValueError(f"method must be 'chord' or 'newton', got {self.method!r}")


class NewtonResult(eqx.Module):
    """What the core returns (arrays; a batch under vmap).

    Attributes:
        value: the unknowns u at the end (the guess itself if it was not finite); for named
            parameter unknowns, their solved values.
        point: the gait's point (rates..., theta_rel) with u put in.
        residual: the residual at `value` (NaN where an event was not reached).
        residual_max: its max-abs (inf if not finite).
        steps: Newton steps applied.
        result: a `RESULTS` item.
        half: the half stride at `value`.
        jacobian: the last Jacobian of the conditions with respect to u (c, k); for
            "newton" it is at `value` once converged (the continuation's tangent uses it).
    """

    value: Float[Array, " k"]
    point: Float[Array, " P"]
    residual: Float[Array, " c"]
    residual_max: Float[Array, ""]
    steps: Int[Array, ""]
    result: RESULTS
    half: HalfStride
    jacobian: Float[Array, "c k"]


class Linear(eqx.Module):
    """Extra linear equations A u = b appended to the conditions (m rows): the arclength
    or natural-parameter equation of a continuation corrector, which makes k conditions
    in k + m unknowns square."""

    A: Float[Array, "m k"]
    b: Float[Array, " m"]

    @property
    def m(self) -> int:
        return self.A.shape[0]


def _codes(n: int, hs: HalfStride, p, finite, newton: Newton, base):
    """(code, failed) of an evaluated point: the failures in precedence order (a later one
    wins: not finite > out of range > no release > no section > `base`)."""
    out, failed = base, jnp.asarray(False)
    for cond, item in (
        (hs.status == RESULTS.no_section, RESULTS.no_section),
        (hs.status == RESULTS.no_release, RESULTS.no_release),
        (jnp.any(jnp.abs(p[:n]) > newton.rate_bound), RESULTS.out_of_range),
        (~finite, RESULTS.not_finite),
    ):
        out = RESULTS.where(cond, item, out)
        failed = failed | cond
    return out, failed


def _classify_point(problem, point, newton, integ) -> NewtonResult:
    res, hs, p = problem.residual_and_half(jnp.zeros((0,)), point, integ)
    rmax = jnp.max(jnp.abs(res)) if res.size else jnp.asarray(0.0)
    base = RESULTS.where(rmax <= newton.residual_tol, RESULTS.successful, RESULTS.newton_failed)
    finite = jnp.all(jnp.isfinite(p)) & _finite_where_reached(res, hs)
    out, _ = _codes(problem.model.n, hs, p, finite, newton, base)
    jac = jnp.zeros((res.shape[0], 0))
    return NewtonResult(jnp.zeros((0,)), p, res, rmax, jnp.asarray(0), out, hs, jac)


def _evaluate(F, newton: Newton, u, args, J_old, fresh, rprev):
    """(J, (r, half, point)) at u of F(u, args) -> (r, (r, half, point)) (a `ShootingFn` with
    has_aux, as optimistix hands it to the step): a fresh Jacobian for "newton"; for "chord"
    the old one while the residual contracts (|r| <= contraction |r_prev|), else a fresh one
    at once.  The chord's Jacobian appears once in the program (a second copy doubled the
    five-link compile time), at the cost of one residual evaluation more when it is refreshed."""
    if newton.method == "newton":
        return jax.jacfwd(F, has_aux=True)(u, args)
    r, aux = F(u, args)
    refresh = fresh | ~(jnp.max(jnp.abs(r)) <= newton.contraction * rprev)
    return jax.lax.cond(
        refresh,
        lambda: jax.jacfwd(F, has_aux=True)(u, args),
        lambda: (J_old, aux),
    )


def _newton_step(J, r, finite):
    """(step, ok): the Newton step J^-1 r by LU (lineax), ok unless J is singular."""
    Jsafe = jnp.where(finite, J, jnp.eye(J.shape[0], J.shape[1]))
    lin = lx.linear_solve(
        lx.MatrixLinearOperator(Jsafe), jnp.where(finite, r, 0.0), lx.LU(), throw=False
    )
    ok = jnp.all(jnp.isfinite(lin.value)) & (lin.result == lx.RESULTS.successful)
    return lin.value, ok


class ShootingFn(eqx.Module):
    """The shooting residual in optimistix's form `fn(y, args)`: y the unknowns (k,), args
    the integration tolerance (None: `integ`'s own; a scalar: rtol = args and atol scaled
    alike), for `optx.root_find` with any of optimistix's root finders, e.g.

        fn = ShootingFn(problem, point)
        sol = optx.root_find(fn, optx.Newton(rtol=1e-11, atol=1e-11), problem.pack(point))

    The integrator's default adjoint is forward mode, which `optx.Newton` and `optx.Chord`
    need (they take `jax.jacfwd`).  The least-squares finders (`optx.Dogleg`,
    `optx.LevenbergMarquardt`) transpose the Jacobian: give them
    `Integrator(adjoint=diffrax.RecursiveCheckpointAdjoint())` and `options={"jac": "bwd"}`.

    Arguments:
        problem: the shooting problem (square, with `linear` appended, for a root find).
        point: the gait's point (rates..., theta_rel) holding the other entries.
        integ: the integrator settings.
        linear: extra equations A u = b appended to the residual.
        has_aux: return (residual, (residual, half stride, full point)), the form
            `ShootingNewton` needs (`optx.root_find(..., has_aux=True)`).
    """

    problem: ShootingProblem
    point: Float[Array, " P"]
    integ: Integrator = Integrator()
    linear: Linear | None = None
    has_aux: bool = eqx.field(static=True, default=False)

    def __call__(self, u, args=None):
        integ = self.integ
        if isinstance(args, StepArgs):  # from `ShootingNewton.step`: a stopped solve's
            # phases get no time to run (`StepArgs`)
            t_max = jnp.where(args.active, integ.t_max, 0.0)
            integ, args = dataclasses.replace(integ, t_max=t_max), args.tol
        if args is not None:
            tol = args
            integ = dataclasses.replace(integ, rtol=tol, atol=tol * (integ.atol / integ.rtol))
        res, hs, p = self.problem.residual_and_half(u, self.point, integ)
        if self.linear is not None:
            res = jnp.concatenate([res, self.linear.A @ u - self.linear.b])
        return (res, (res, hs, p)) if self.has_aux else res


class StepArgs(eqx.Module):
    """`args` of a root find by `ShootingNewton` (`newton_solve` passes one; a plain
    tolerance works too): the integration tolerance a root is accepted at, and, in what
    `step` evaluates `ShootingFn` with, its tolerance for this step and whether this solve
    is still running.

    A solve that has stopped takes no more steps, except under `vmap`: there the loop runs
    its body for every member until the last one stops, and throws away what the stopped
    ones compute.  A stopped member that never reaches its event (no release, no section)
    would integrate up to `t_max` again at every one of those steps, and every member of
    its batch would wait for it at each (measured: the two-link search's non-converging
    guesses 33.7 ms each with `--strategy vmap`, 2.5 ms with `map`;
    `benchmarks/bench_lockstep.py`).  Its phases get no time to run instead (t_max = 0):
    what they would give is thrown away, so no result changes, and a solve that is not
    batched never calls `step` once it has stopped (`active` is always True there)."""

    tol: Float[Array, ""]
    active: Bool[Array, ""]


class NewtonState(eqx.Module):
    """`ShootingNewton`'s state between steps.

    Attributes:
        evaluations: residual evaluations so far (one per step; the last takes no step).
        stop: the solve has ended (converged, or a failure in `result`).
        result: a `RESULTS` item: successful, or the failure that stopped the solve.
        residual_max: max |residual| at the last evaluation (inf if not finite; inf at
            the start).
        tol: the integration tolerance of the last evaluation (the loosest at the start).
        jacobian: the last Jacobian (the chord's, reused while the residual contracts).
        small: the last step was within atol + rtol |u|.
    """

    evaluations: Int[Array, ""]
    stop: Bool[Array, ""]
    result: RESULTS
    residual_max: Float[Array, ""]
    tol: Float[Array, ""]
    jacobian: Float[Array, "c k"]
    small: Bool[Array, ""]


class ShootingNewton(optx.AbstractRootFinder):
    """The Newton core as an optimistix root finder, for `ShootingFn(..., has_aux=True)`
    with `args` the integration tolerance a root is accepted at (`integ.rtol`):

        optx.root_find(fn, ShootingNewton(problem, newton, loose), u0, args=tol,
                       has_aux=True, max_steps=None, adjoint=ThroughIterations(),
                       throw=False)

    Each `step` evaluates the residual at y (inexact Newton: at a tolerance between `args`
    and `loose`), classifies it (converged, out of the box, not finite, an event not
    reached, the step cap; then a singular Jacobian) and takes the Newton step unless it
    stopped; `terminate` reads that.  The jaxbrach `RESULTS` item is `state.result`
    (the optimistix result says only successful, nonlinear_max_steps_reached, singular,
    nonfinite or nonlinear_divergence).

    Options: "not_finite" (a bool): the start is not finite (the solve ends at once with
    RESULTS.not_finite, nothing evaluated), besides a non-finite y0.

    Arguments:
        problem: the shooting problem (its rates and parameter unknowns are range-checked).
        newton: the Newton settings (rtol and atol: the step test).
        loose: the loosest integration tolerance of the inexact Newton; None: every step
            at `args`.
    """

    problem: ShootingProblem
    newton: Newton = Newton()
    loose: Float[Array, ""] | None = None

    @property
    def rtol(self):
        return self.newton.rtol

    @property
    def atol(self):
        return self.newton.atol

    @property
    def norm(self):
        return optx.max_norm

    def init(self, fn, y, args, options, f_struct, aux_struct, tags) -> NewtonState:
        del fn, aux_struct, tags
        floor = _floor(args)
        loose = floor if self.loose is None else jnp.maximum(jnp.asarray(self.loose), floor)
        bad = ~jnp.all(jnp.isfinite(y)) | jnp.asarray(options.get("not_finite", False))
        return NewtonState(
            evaluations=jnp.asarray(0),
            stop=bad,
            result=RESULTS.where(bad, RESULTS.not_finite, RESULTS.successful),
            residual_max=jnp.asarray(jnp.inf),
            tol=loose,
            jacobian=jnp.zeros((f_struct.shape[0], y.shape[0])),
            small=jnp.isinf(jnp.asarray(self.rtol)) | jnp.isinf(jnp.asarray(self.atol)),
        )

    def step(self, fn, y, args, options, state: NewtonState, tags):
        del options, tags
        newton, floor = self.newton, _floor(args)
        loose = floor if self.loose is None else jnp.maximum(jnp.asarray(self.loose), floor)
        rprev = state.residual_max
        tol = jnp.minimum(state.tol, jnp.clip(INEXACT_FACTOR * rprev, floor, loose))
        fresh = state.evaluations == 0  # chord: `_evaluate` refreshes when it must
        # what `fn` is called with has the form of `args`: a StepArgs says who is running
        at = StepArgs(tol, ~state.stop) if isinstance(args, StepArgs) else tol
        J, (r, hs, p) = _evaluate(fn, newton, y, at, state.jacobian, fresh, rprev)
        rmax = jnp.max(jnp.abs(r))
        finite = jnp.all(jnp.isfinite(y)) & _finite_where_reached(r, hs) & jnp.all(jnp.isfinite(J))
        converged = (rmax <= newton.residual_tol) & (tol <= floor) & state.small
        failed = (state.evaluations >= newton.max_steps) & ~converged
        base = RESULTS.where(failed, RESULTS.newton_failed, RESULTS.successful)
        out, bad = _codes(self.problem.model.n, hs, p, finite, newton, base)
        physical = _parameters_in_range(self.problem, y)
        bad = bad | ~physical
        out = RESULTS.where(~physical, RESULTS.out_of_range, out)
        stop = converged | failed | bad
        step, step_ok = _newton_step(J, r, finite)
        out = RESULTS.where(~stop & ~step_ok, RESULTS.singular_jacobian, out)
        stop = stop | ~step_ok
        new_state = NewtonState(
            evaluations=state.evaluations + 1,
            stop=stop,
            result=out,
            residual_max=jnp.where(finite, rmax, jnp.inf),
            tol=tol,
            jacobian=J,
            small=_step_small(step, y, newton),
        )
        return jnp.where(stop, y, y - step), new_state, (r, hs, p)

    def terminate(self, fn, y, args, options, state: NewtonState, tags):
        del fn, y, args, options, tags
        return state.stop, _optx_result(state.result)

    def postprocess(self, fn, y, aux, args, options, state: NewtonState, tags, result):
        del fn, args, options, tags, result
        r, hs, p = aux  # nothing evaluated (a non-finite start): NaN residual, as reported
        evaluated = state.evaluations > 0
        r = jnp.where(evaluated, r, jnp.nan)
        hs = dataclasses.replace(hs, status=RESULTS.where(evaluated, hs.status, state.result))
        return y, (r, hs, p), {}


@functools.cache
def _optx_values() -> np.ndarray:
    """The optimistix result value standing for each `RESULTS` value: optimistix's own items
    themselves, the step cap nonlinear_max_steps_reached, a singular Jacobian singular, not
    finite nonfinite; every other failure (out of range, an event not reached) is
    nonlinear_divergence.

    Built at the first trace, not at import: `RESULTS.promote` runs a JAX operation, and a
    JAX operation at import would start the backend before a `--distributed` command can
    join its cluster (`distributed.join`).  Concrete inside the trace
    (`jax.ensure_compile_time_eval`)."""
    out = np.full(len(RESULT_NAMES), int(optx.RESULTS.nonlinear_divergence._value), np.int32)
    with jax.ensure_compile_time_eval():
        inherited = [(RESULTS.promote(it), it) for it in optx.RESULTS._name_to_item.values()]
    for ours, theirs in inherited + [
        (RESULTS.newton_failed, optx.RESULTS.nonlinear_max_steps_reached),
        (RESULTS.singular_jacobian, optx.RESULTS.singular),
        (RESULTS.not_finite, optx.RESULTS.nonfinite),
    ]:
        out[int(ours._value)] = int(theirs._value)
    return out


def _optx_result(result: RESULTS) -> optx.RESULTS:
    """The optimistix result standing for a `RESULTS` item (`_optx_values`): one lookup, the
    cheapest form under vmap (a chain of `where`s is 0.5% more of the batched search's
    program)."""
    value = jnp.asarray(_optx_values())[result._value]
    return eqx.tree_at(lambda item: item._value, optx.RESULTS.successful, value)


def _through_iterations_loop(cond_fun, body_fun, init_val, max_steps=None):
    if max_steps is None:
        return jax.lax.while_loop(cond_fun, body_fun, init_val)
    return eqxi.while_loop(cond_fun, body_fun, init_val, max_steps=max_steps, kind="lax")


class ThroughIterations(optx.AbstractAdjoint):
    """Differentiate a root find through its iterations (forward mode: `jax.jacfwd`,
    `jax.jvp`), as a plain `lax.while_loop`: every output, the auxiliary ones (the half
    stride, the point) included, carries its tangent, and no linear solve can raise.
    (`optx.ImplicitAdjoint` gives the root's tangent only, its aux's being zero.)"""

    def apply(self, primal_fn, rewrite_fn, inputs, tags):
        del rewrite_fn, tags
        return primal_fn(inputs + (_through_iterations_loop,))


def newton_solve(
    problem: ShootingProblem,
    u0,
    point,
    newton: Newton = Newton(),
    integ: Integrator = Integrator(),
    loose=None,
    linear: Linear | None = None,
) -> NewtonResult:
    """Newton on `problem.residual(u, point)` from u0 (square, with `linear` appended): the
    root finder `ShootingNewton` run by `optx.root_find`.

    Arguments:
        problem: the shooting problem (square, with `linear` appended).
        u0: (k,) initial unknowns.
        point: the gait's point (rates..., theta_rel) for the held values.
        newton: the Newton settings.
        integ: the integrator settings.
        loose: the loosest integration tolerance of the inexact Newton; None: every step at
            `integ`'s own tolerance.
        linear: extra equations A u = b (a continuation corrector's); `residual` and
            `jacobian` of the result are the conditions' only.

    Returns:
        A `NewtonResult` (a batch of them under `jax.vmap`).

    Raises:
        ValueError: (at trace time) for a non-square problem.
    """
    _check_square(problem, linear)
    if not problem.unknowns:  # nothing to solve for (the point-mass model): classify the point
        return _classify_point(problem, point, newton, integ)
    u0, point = jnp.asarray(u0, float), jnp.asarray(point, float)
    bad0 = ~jnp.all(jnp.isfinite(u0)) | ~jnp.all(jnp.isfinite(point))
    sol = optx.root_find(
        ShootingFn(problem, point, integ, linear, has_aux=True),
        ShootingNewton(problem, newton, loose),
        jnp.where(bad0, 0.0, u0),
        args=StepArgs(jnp.asarray(integ.rtol), jnp.asarray(True)),
        options={"not_finite": bad0},
        has_aux=True,
        max_steps=None,  # the solver's own cap: `newton.max_steps`
        adjoint=ThroughIterations(),
        throw=False,
    )
    r, hs, p = sol.aux
    u = jnp.where(bad0, u0, sol.value)
    p = jnp.where(bad0, point, p)
    state = sol.state
    steps = jnp.maximum(state.evaluations - 1, 0)  # Newton steps applied (the last takes none)
    nc = problem.n_conditions
    return NewtonResult(
        u, p, r[:nc], state.residual_max, steps, state.result, hs, state.jacobian[:nc]
    )


def _floor(args):
    """The integration tolerance a root is accepted at: `args` of the root find."""
    return jnp.asarray(args.tol if isinstance(args, StepArgs) else args)


def _finite_where_reached(r, hs: HalfStride):
    """Whether the residual is finite, where its half stride reached its events (else it is
    NaN by design, `gait.shooting.residual`, and the event code reports the failure)."""
    reached = hs.status == RESULTS.successful
    return jnp.all(jnp.isfinite(jnp.where(reached, r, 0.0)))


def _check_square(problem: ShootingProblem, linear: Linear | None) -> None:
    """Refuse a system that is not square (with the linear equations appended)."""
    if linear is None:
        problem.check_square()
    elif len(problem.unknowns) != problem.n_conditions + linear.m:
        raise ValueError(
            f"{len(problem.unknowns)} unknowns for {problem.n_conditions} conditions and "
            f"{linear.m} linear equation(s): not square"
        )


def _step_small(step, u, newton: Newton):
    """Whether the step is within atol + rtol |u| (max-norm); always, where either is inf
    (the residual test alone: inf * 0 would be NaN at a zero component of u)."""
    off = jnp.isinf(jnp.asarray(newton.rtol)) | jnp.isinf(jnp.asarray(newton.atol))
    bound = jnp.where(off, jnp.inf, newton.atol + jnp.where(off, 0.0, newton.rtol) * jnp.abs(u))
    return jnp.all(jnp.abs(step) <= bound)


def _parameters_in_range(problem: ShootingProblem, u):
    """Whether the named-parameter unknowns in u are physical (`parameters.in_range`)."""
    model, _ = problem.place(u, jnp.zeros(problem.model.n + 1))
    ok = jnp.asarray(True)
    for name in problem.unknowns:
        if name in model.params:
            ok = ok & in_range(model.structure, model.params, name)
    return ok
