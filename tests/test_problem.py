"""The shooting problem over any unknowns, the one Newton core and the one result vocabulary."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxbrach as jb
from jaxbrach.gait.problem import ShootingProblem
from jaxbrach.reproduce.published import published_rates
from jaxbrach.searcher import SearchSettings, batch_newton
from jaxbrach.solver.results import RESULT_NAMES, RESULTS, result_name
from jaxbrach.solver.solve import solve_problem

TWO = list(published_rates("two-link", "continuous"))
THREE = (list(published_rates("three-link", "ricochet")), 20.0)


def test_results_extend_optimistix_and_name_every_item():
    assert issubclass(RESULTS, optx.RESULTS)
    assert RESULTS.promote(optx.RESULTS.singular) == RESULTS.singular
    for i, name in enumerate(RESULT_NAMES):
        assert result_name(getattr(RESULTS, name)) == name and result_name(i) == name
    with pytest.raises(ValueError, match="not a RESULTS"):
        result_name("converged")


def test_unknowns_may_be_named_parameters_and_the_problem_need_not_be_square():
    """Three-link ricochet with (rates, release, torso.com) unknown: 3 conditions in 5
    unknowns.  jacfwd and jacrev agree and match central differences."""
    model = jb.three_link()
    gait = jb.Gait("ricochet")
    unknowns = ("rate:1", "rate:2", "rate:3", "release", "torso.com")
    prob = ShootingProblem(model, gait, unknowns)
    assert prob.n_conditions == 3 and not prob.square
    point = jnp.asarray([*THREE[0], np.radians(THREE[1])])
    u = prob.pack(point) * 1.01
    fwd = eqx.filter_jit(lambda *a: jax.jacfwd(prob.residual)(*a))(u, point, jb.Integrator())
    rev_integ = jb.Integrator(adjoint=diffrax.RecursiveCheckpointAdjoint())
    rev = eqx.filter_jit(lambda *a: jax.jacrev(prob.residual)(*a))(u, point, rev_integ)
    assert fwd.shape == (3, 5)
    np.testing.assert_allclose(fwd, rev, rtol=1e-8, atol=1e-8)
    res = eqx.filter_jit(prob.residual)
    h = 1e-6
    fd = np.stack(
        [
            (
                res(u.at[j].add(h), point, jb.Integrator())
                - res(u.at[j].add(-h), point, jb.Integrator())
            )
            / (2 * h)
            for j in range(5)
        ],
        axis=1,
    )
    np.testing.assert_allclose(fwd, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))


def test_bad_unknowns_are_refused():
    with pytest.raises(ValueError, match="not among"):
        ShootingProblem(jb.two_link(), jb.Gait("continuous"), ("rate:1", "release"))
    with pytest.raises(ValueError, match="distinct"):
        ShootingProblem(jb.two_link(), jb.Gait("continuous"), ("rate:1", "rate:1"))
    prob = ShootingProblem(jb.two_link(), jb.Gait("continuous"), ("rate:1",))
    with pytest.raises(ValueError, match="free 1 more"):
        prob.check_square()


def test_vmap_of_the_single_solve_equals_separate_solves():
    """`solve_problem` is pure JAX: vmapped over 8 guesses it gives the codes and roots of
    8 separate solves (some converge, some fail)."""
    model = jb.two_link().anonymous()
    gait = jb.Gait("continuous")
    prob = ShootingProblem(model, gait, ("rate:1", "rate:2"))
    guesses = np.array(
        [
            TWO,
            [1.6, 11.6],
            [3.5, 10.2],
            [3.6, 10.1],
            [0.0, 0.0],
            [np.nan, 1.0],
            [300.0, 1.0],
            [2.0, 12.5],
        ]
    )
    newton = jb.Newton()
    batch = jax.vmap(lambda u: solve_problem(prob, u, u, newton, jb.Integrator()))(
        jnp.asarray(guesses)
    )
    names = []
    for i, g in enumerate(guesses):
        one = solve_problem(prob, jnp.asarray(g), jnp.asarray(g), newton, jb.Integrator())
        name = result_name(one.result)
        names.append(name)
        assert result_name(jax.tree.map(lambda x: x[i], batch.result)) == name
        if name == "successful":
            np.testing.assert_allclose(batch.params[i], one.params, rtol=0, atol=1e-12)
            assert float(one.residual_max) <= 1e-10
    assert names.count("successful") >= 4 and {"no_section", "not_finite", "out_of_range"} <= set(
        names
    )


POISONED = {  # guess -> the code both `solve` and the search give it
    "nan": ([np.nan, 1.0], "not_finite"),
    "inf": ([np.inf, 1.0], "not_finite"),
    "huge": ([1e3, -1e3], "out_of_range"),
    "at rest": ([0.0, 0.0], "no_section"),
}


def test_solve_and_search_give_the_same_codes_to_poisoned_guesses():
    model = jb.two_link()
    gait = jb.Gait("continuous")
    rows = np.array([g for g, _ in POISONED.values()])
    batch = batch_newton(model, gait, rows, settings=SearchSettings(chunk=64))  # test_search's
    for (name, (guess, want)), c in zip(POISONED.items(), batch.code):
        assert RESULT_NAMES[int(c)] == want, name
        if np.all(np.isfinite(guess)):
            assert jb.solve(model, gait, guess).result_name == want, name
        else:
            with pytest.raises(ValueError, match="finite"):  # refused at the API edge
                jb.solve(model, gait, guess)
            u = jnp.asarray(guess, float)
            prob = ShootingProblem(model.anonymous(), gait, ("rate:1", "rate:2"))
            assert result_name(solve_problem(prob, u, u).result) == want, name


def test_a_guess_that_never_releases_gets_the_same_code_from_solve_and_search():
    model = jb.three_link()
    gait = jb.Gait("ricochet")
    guess = [0.5, 0.5, 0.0]  # far too slow to swing up to 60 degrees
    sol = jb.solve(model, gait, guess, release_deg=60.0)
    settings = SearchSettings(chunk=16)  # test_search's three-link program: no new compile
    batch = batch_newton(model, gait, np.array([guess]), release_deg=60.0, settings=settings)
    assert sol.result_name == RESULT_NAMES[int(batch.code[0])] == "no_release"
