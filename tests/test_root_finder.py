"""The Newton core as an optimistix root finder (`solver/newton.py`): `ShootingNewton` run by
`optx.root_find` is `newton_solve`, and `ShootingFn` is the shooting residual in the form
optimistix's own root finders take."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxbrach as jb
from jaxbrach.gait.problem import ShootingProblem
from jaxbrach.solver.newton import (
    Newton,
    NewtonState,
    ShootingFn,
    ShootingNewton,
    StepArgs,
    ThroughIterations,
    _optx_result,
)
from jaxbrach.solver.results import RESULTS, result_name

GUESS = [1.55, 11.7]  # the published two-link continuous gait's guess (README, benchmarks)


@pytest.fixture(scope="module")
def problem():
    return ShootingProblem(jb.two_link().anonymous(), jb.Gait("continuous"), ("rate:1", "rate:2"))


@pytest.fixture(scope="module")
def published():
    sol = jb.solve(jb.two_link(), "continuous", GUESS)
    assert sol.result_name == "successful"
    return sol


def test_optimistix_newton_on_the_shooting_fn_finds_the_published_root(problem, published):
    point = jnp.asarray(GUESS)
    fn = ShootingFn(problem, point)
    sol = optx.root_find(fn, optx.Newton(rtol=1e-11, atol=1e-11), problem.pack(point), throw=False)
    assert sol.result == optx.RESULTS.successful
    root = np.asarray(sol.value)
    np.testing.assert_allclose(root, np.asarray(published.params), rtol=0, atol=1e-10)
    assert float(jnp.max(jnp.abs(fn(sol.value)))) <= 1e-10


@eqx.filter_jit
def _root_find(problem, u0, not_finite, newton, integ):
    """`ShootingNewton` by `optx.root_find` (as `newton_solve` runs it), vmapped."""

    def one(u, bad):
        return optx.root_find(
            ShootingFn(problem, u, integ, has_aux=True),
            ShootingNewton(problem, newton),
            u,
            args=jnp.asarray(integ.rtol),
            options={"not_finite": bad},
            has_aux=True,
            max_steps=None,
            adjoint=ThroughIterations(),
            throw=False,
        )

    return jax.vmap(one)(u0, not_finite)


def test_the_root_finder_is_the_newton_core_and_one_bad_member_spoils_nothing(problem, published):
    """Under vmap: the published root bit for bit with `solve`'s iteration count, beside
    members that fail (no section, out of range, a non-finite start); each failure is a
    `RESULTS` item in the state and an optimistix result, never NaNs as an answer."""
    guesses = jnp.asarray([GUESS, [0.0, 0.0], [1e3, -1e3], [0.0, 1.0]])
    not_finite = jnp.asarray([False, False, False, True])
    sol = _root_find(problem, guesses, not_finite, Newton(), jb.Integrator())
    assert isinstance(sol.state, NewtonState)
    codes = [result_name(int(c)) for c in np.asarray(sol.state.result._value)]
    assert codes == ["successful", "no_section", "out_of_range", "not_finite"]
    optx_codes = np.asarray(sol.result._value)
    expected = [
        optx.RESULTS.successful,
        optx.RESULTS.nonlinear_divergence,
        optx.RESULTS.nonlinear_divergence,
        optx.RESULTS.nonfinite,
    ]
    assert optx_codes.tolist() == [int(e._value) for e in expected]
    # the converged member is `solve`'s root, bit for bit, in as many Newton steps
    np.testing.assert_array_equal(np.asarray(sol.value[0]), np.asarray(published.params))
    assert int(sol.state.evaluations[0]) - 1 == int(published.iterations)
    r, half, point = sol.aux
    np.testing.assert_array_equal(np.asarray(r[0]), np.asarray(published.residual))
    assert float(half.t_section[0]) == float(published.half.t_section)
    np.testing.assert_array_equal(np.asarray(point[0]), np.asarray(published.params))
    # failures stop at once, at finite iterates; nothing evaluated: a NaN residual
    assert np.all(np.isfinite(np.asarray(sol.value)))
    assert int(sol.state.evaluations[3]) == 0 and np.all(np.isnan(np.asarray(r[3])))
    assert result_name(int(half.status._value[3])) == "not_finite"
    assert np.all(np.asarray(sol.state.evaluations[1:3]) == 1)


def test_optimistix_results_stand_for_the_codes():
    cases = {
        "successful": optx.RESULTS.successful,
        "newton_failed": optx.RESULTS.nonlinear_max_steps_reached,
        "singular_jacobian": optx.RESULTS.singular,
        "not_finite": optx.RESULTS.nonfinite,
        "out_of_range": optx.RESULTS.nonlinear_divergence,
        "no_release": optx.RESULTS.nonlinear_divergence,
        "no_section": optx.RESULTS.nonlinear_divergence,
    }
    for name, theirs in cases.items():
        assert bool(_optx_result(getattr(RESULTS, name)) == theirs), name


def test_the_settings_are_the_root_finders_tolerances(problem):
    solver = ShootingNewton(problem, Newton(rtol=1e-9, atol=1e-8))
    assert isinstance(solver, optx.AbstractRootFinder)
    assert (solver.rtol, solver.atol, solver.norm) == (1e-9, 1e-8, optx.max_norm)


def test_a_stopped_member_integrates_nothing_and_a_running_one_as_before(problem, published):
    """`StepArgs`: a running solve's evaluation is the plain residual, bit for bit (the
    tolerance as a plain `args`); a stopped member's (under vmap the loop still runs its
    body) has no time to reach its event, so it costs no integration, and its values are
    never used (the vmap and map strategies agree: tests/test_search.py)."""
    fn = ShootingFn(problem, jnp.asarray(GUESS), jb.Integrator(), has_aux=True)
    tol = jnp.asarray(1e-12)

    @jax.jit
    def both(u):
        return fn(u, tol), fn(u, StepArgs(tol, jnp.asarray(True))), fn(u, StepArgs(tol, False))

    u = jnp.asarray(published.params)
    (r, (_, half, _)), (r_on, (_, half_on, _)), (_, (_, half_off, _)) = both(u)
    np.testing.assert_array_equal(np.asarray(r_on), np.asarray(r))
    assert float(half_on.t_section) == float(half.t_section) > 0.1
    assert result_name(int(half.status._value)) == "successful"
    assert result_name(int(half_off.status._value)) == "no_section"
    assert float(half_off.t_section) == 0.0  # no time to run: nothing integrated
