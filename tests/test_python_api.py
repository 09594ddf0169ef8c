"""The Python API as a researcher meets it in a notebook (issue 15): one test per silent
wrong answer or rough edge found by trying it, each failing on the code before."""

import json
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.figure import Figure

import jaxbrach as jb
from jaxbrach.reproduce.published import published_rates

TWO_LINK = tuple(published_rates("two-link", "continuous"))
THREE_LINK = tuple(published_rates("three-link", "ricochet"))  # at release 20 degrees


@pytest.fixture(scope="module")
def two():
    return jb.solve("two-link", "continuous", TWO_LINK)


@pytest.fixture(scope="module")
def three():
    return jb.solve(jb.three_link(), jb.Gait("ricochet"), THREE_LINK, release_deg=20.0)


# ------------------------------------------------------------ no silent wrong answers
def test_residual_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="4 numbers .*release angle"):
        jb.residual(jb.three_link(), jb.Gait("ricochet"), jnp.array(THREE_LINK), jb.Integrator())


def test_residual_is_nan_where_the_event_is_not_reached(two):
    # released at 80 degrees: rates this small never swing that far
    res, half = jb.residual("three-link", "ricochet", jnp.array([1.0, 2.0, 3.0, 1.4]),
                            jb.Integrator())  # fmt: skip
    assert half.status == jb.RESULTS.no_release
    assert np.all(np.isnan(np.asarray(res)))
    # and a reached one is finite (zero at the gait)
    res, half = jb.residual("two-link", "continuous", two.params, jb.Integrator())
    assert half.status == jb.RESULTS.successful and np.max(np.abs(res)) < 1e-10


def test_newton_cannot_converge_on_a_missing_section():
    sol = jb.solve("two-link", "continuous", [50.0, -40.0])
    assert sol.result_name == "no_section" and not bool(sol.converged)
    assert int(sol.iterations) == 0  # stopped at once, not 40 steps on a meaningless residual
    assert np.isnan(float(sol.residual_max))


def test_a_report_with_another_gait_or_model_is_refused(three):
    with pytest.raises(ValueError, match="not .*continuous|gait=sol.gait"):
        jb.solution_report(jb.three_link(), jb.Gait("continuous"), three)
    with pytest.raises(ValueError, match="three-link model, not two-link"):
        jb.solution_report(jb.two_link(), jb.Gait("ricochet"), three)
    # without the model recorded (solve_problem), the parameter count still catches it
    bare = type(three)(three.params, three.residual, three.residual_max, three.iterations,
                       three.result, three.half, three.value)  # fmt: skip
    with pytest.raises(ValueError, match="4 parameters"):
        jb.solution_report(jb.three_link(), jb.Gait("continuous"), bare)


def test_release_in_radians_by_mistake_warns(three):
    with pytest.warns(UserWarning, match=r"0\.35 rad = 20\.05 degrees"):
        sol = jb.solve("three-link", "ricochet", THREE_LINK, release_deg=0.35)
    assert not bool(sol.converged)


def test_a_release_in_the_wrong_unit_is_said_everywhere_an_angle_enters():
    """Degrees in a point's radians slot are refused (it says which unit and what to
    pass), radians in a degrees slot warned about: before anything is compiled."""
    from jaxbrach.gait.angles import ReleaseUnitWarning

    two, ric = jb.two_link(), jb.Gait("ricochet")
    degrees = [1.0, 2.0, 20.0]  # the release given as 20 (degrees) in a radians slot
    says = r"point\[2\] = 20: the release angle here is in radians, in \(0, pi\); 20 looks "
    says += r"like degrees: math.radians\(20\) = 0.349066 rad"
    with pytest.warns(ReleaseUnitWarning, match=r"to 1.047 is below 2 degrees"):
        with pytest.raises(ValueError, match=says):
            jb.continue_gait(two, ric, degrees, "release", 1.047)
    with pytest.warns(ReleaseUnitWarning, match=r"release_deg 0.35 is below 2 degrees"):
        with pytest.raises(ValueError, match=says):
            jb.homotopy(two, ric, degrees, "three-link", release_deg=0.35)
    with pytest.raises(ValueError, match=says):
        jb.family_dimension(two, ric, degrees)
    with pytest.raises(ValueError, match=r"solution\[2\] = 20: .* looks like degrees"):
        jb.sensitivity(two, ric, degrees, "g")
    with pytest.raises(ValueError, match=r"release = 20: .* looks like degrees"):
        jb.floquet(jb.get_model("rigid-body"), ric, [1.0, 2.0], 20.0)
    with pytest.raises(ValueError, match=r"point\[2\] = -0.1: .* in \(0, pi\)$"):
        jb.continue_gait(two, ric, [1.0, 2.0, -0.1], "release", 30.0)


def test_crossing_with_an_angle_release_is_refused():
    with pytest.raises(ValueError, match="crossing applies to the continuous"):
        jb.solve("three-link", jb.Gait("ricochet", crossing=2), THREE_LINK, release_deg=20.0)


# ------------------------------------------------------------ results describe themselves
def test_solution_knows_its_model_gait_and_quantities(three):
    rep = jb.report(three, strides=1)
    assert three.model.name == "three-link" and three.gait == jb.Gait("ricochet")
    assert float(three.release_deg) == pytest.approx(20.0, abs=1e-12)
    assert float(three.release_rad) == pytest.approx(np.radians(20.0), abs=1e-15)
    np.testing.assert_allclose(np.asarray(three.rates), rep["rates"], rtol=0, atol=0)
    assert float(three.period) == pytest.approx(rep["stride_period"], rel=1e-12)
    assert float(three.stride_period) == float(three.period)  # the JSON's name too
    assert float(three.stride_length) == pytest.approx(rep["stride_length"], rel=1e-9)
    assert float(three.energy) == pytest.approx(rep["energy"], rel=1e-12)
    assert rep["result_name"] == three.result_name == "successful"
    assert jb.report(three, strides=1) == jb.solution_report("three-link", "ricochet", three, 1)


def test_repr_is_short_and_readable(two, three):
    for sol in (two, three):
        text = repr(sol)
        assert len(text) < 800, text
        assert sol.model.name in text and "successful" in text and "1/s" in text
        assert f"{float(sol.rates[0]):.10g}"[:8] in text
    assert "released at 20 deg" in repr(three)
    assert "period 0.864238 s" in repr(two)  # the published gait's stride period


def test_a_solution_is_taken_where_a_gait_is_and_wrong_objects_say_what_to_pass(two, tmp_path):
    """A Solution of jb.solve stands for its model, gait and point (save_solution,
    continue_gait, floquet); the wrong object is a TypeError that says what to pass, and
    another model's solution is refused by name, before anything runs."""
    a = json.loads(open(jb.save_solution(tmp_path / "a.json", two)).read())
    b = jb.save_solution(tmp_path / "b.json", jb.two_link(), "continuous", jb.report(two))
    b = json.loads(open(b).read())
    assert a["rates"] == b["rates"] and a["residual"] == b["residual"] and a["verified"]
    few = jb.Continuation(max_points=2)
    f1 = jb.continue_gait(two, "g", 9.81 / 2, settings=few)
    f2 = jb.continue_gait(jb.two_link(), "continuous", two, "g", to=9.81 / 2, settings=few)
    np.testing.assert_array_equal(f1.branch.points[-1].point, f2.branch.points[-1].point)
    fq = jb.floquet(two)
    assert fq.smooth is False  # massive hands: the catch-speed fit instead
    assert repr(fq).startswith("Floquet: two-link continuous: not smooth (")
    for obj, head in ((f1.branch, "Branch in g: 2 points from 9.81 to "), (f1.branch.points[0],
                      "Point(param 9.81; point 1.550518911, 11.7330439")):  # fmt: skip
        assert repr(obj).startswith(head) and len(repr(obj)) < 300, repr(obj)
    other = "a gait of the two-link model, not of three-link: pass its own model"
    with pytest.raises(ValueError, match=other):
        jb.sensitivity(jb.three_link(), "continuous", two, "g")
    with pytest.raises(ValueError, match=other):
        jb.floquet(jb.three_link(), "continuous", two)
    with pytest.raises(ValueError, match=other):
        jb.continue_gait(jb.three_link(), "continuous", two, "g")
    with pytest.raises(TypeError, match=r"report takes a Solution .* family.end_gait"):
        jb.report(f1)
    with pytest.raises(TypeError, match="got Branch: pass the Family itself"):
        jb.plot.branch(f1.branch)
    with pytest.raises(TypeError, match=r"save_solution takes \(path, sol\)"):
        jb.save_solution(tmp_path / "c.json", jb.two_link(), "continuous")
    with pytest.raises(TypeError, match=r"floquet takes \(model, gait, rates"):
        jb.floquet(jb.two_link())
    with pytest.raises(TypeError, match=r"continue_gait takes \(model, gait, point, param"):
        jb.continue_gait(jb.two_link(), "continuous", TWO_LINK)
    assert not (tmp_path / "c.json").exists()


# ------------------------------------------------------------ one vocabulary
def test_names_are_accepted_everywhere(two):
    p = jnp.asarray(TWO_LINK)
    r_obj, _ = jb.residual(jb.two_link(), jb.Gait("continuous"), p, jb.Integrator())
    r_name, _ = jb.residual("two-link", "continuous", p, jb.Integrator())
    np.testing.assert_array_equal(np.asarray(r_obj), np.asarray(r_name))
    np.testing.assert_array_equal(
        np.asarray(jb.jacobian("two-link", "continuous", p)),
        np.asarray(jb.jacobian(jb.two_link(), jb.Gait("continuous"), p)),
    )
    rep = jb.solution_report("two-link", "continuous", two, strides=1)
    assert rep["model"] == "two-link" and rep["converged"]
    with pytest.raises(ValueError, match="unknown model 'four-link'.*two-link"):
        jb.solve("four-link", "continuous", TWO_LINK)
    with pytest.raises(TypeError, match="model must be a jaxbrach model"):
        jb.solve(3, "continuous", TWO_LINK)
    with pytest.raises(ValueError, match="unknown gait 'walking'"):
        jb.solve("two-link", "walking", TWO_LINK)


def test_one_set_of_result_names():
    assert jb.result_name(0) == "successful" == jb.RESULT_NAMES[0]
    assert jb.result_name(jb.RESULTS.no_section) == "no_section"
    for value, name in enumerate(jb.RESULT_NAMES):
        assert jb.SEARCH_CODES[value] == name


# ------------------------------------------------------------ errors worded for Python
def test_errors_name_the_python_arguments():
    with pytest.raises(ValueError, match=r"fix_rates=\[5\]: indices are 0-based.*0\.\.1"):
        jb.solve("two-link", "continuous", TWO_LINK, fix_rates=[5])
    with pytest.raises(ValueError, match="flat sequence.*use jaxbrach.search for many"):
        jb.solve("two-link", "continuous", [list(TWO_LINK)])
    with pytest.raises(ValueError, match="pass release_deg="):
        jb.solve("three-link", "ricochet", THREE_LINK)
    with pytest.raises(ValueError, match="release_deg= applies to the ricochet gait only"):
        jb.solve("two-link", "continuous", TWO_LINK, release_deg=20.0)
    with pytest.raises(ValueError, match="needs 2 rates"):
        jb.solve("two-link", "continuous", [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="^to must be a finite number, got nan"):
        jb.continue_gait("two-link", "continuous", TWO_LINK, "g", float("nan"))
    with pytest.raises(ValueError, match="^via_release applies to a continuous-contact source"):
        jb.homotopy("three-link", "ricochet", [*THREE_LINK, 0.35], "five-link", via_release=20.0)


# ------------------------------------------------------------ derivatives
def test_vmap_and_jit_of_solve_equal_separate_solves(two):
    guesses = jnp.array([[1.55, 11.7], [1.56, 11.76], [50.0, -40.0]])
    batch = jax.vmap(lambda g: jb.solve("two-link", "continuous", g))(guesses)
    assert len(batch) == 3 and "2 successful" in repr(batch)
    for i in range(3):
        one = jb.solve("two-link", "continuous", np.asarray(guesses[i]))
        assert int(batch.result._value[i]) == int(one.result._value)
        if bool(one.converged):
            np.testing.assert_allclose(np.asarray(batch.rates[i]), np.asarray(one.rates),
                                       rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.asarray(batch.stride_length[:2]), float(two.stride_length),
                               rtol=1e-9)  # fmt: skip
    jitted = jax.jit(lambda g: jb.solve("two-link", "continuous", g).rates)(guesses[0])
    np.testing.assert_allclose(np.asarray(jitted), np.asarray(two.rates), rtol=1e-12)


def test_jacfwd_of_solve_is_the_sensitivity(two):
    name = "arm.mass"
    model = jb.two_link()
    m0 = float(model.params[name])

    def rates(mass):
        return jb.solve(model.replace({name: mass}), "continuous", TWO_LINK).rates

    d = np.asarray(jax.jacfwd(rates)(jnp.asarray(m0)))
    sens = jb.sensitivity(model, "continuous", two, [name])
    np.testing.assert_allclose(d, np.asarray(sens.rates)[0], rtol=1e-6)
    text = repr(sens)  # short: the derivatives, not the dataclass's every field
    assert text.startswith("Sensitivity: two-link continuous") and len(text) < 400, text
    assert f"d/d arm.mass: rates [{float(sens.rates[0][0]):.4g}" in text


def test_grad_of_solve_says_what_to_use_instead():
    with pytest.raises(ValueError, match="jax.jacfwd"):
        jax.grad(lambda g: jb.solve("two-link", "continuous", g).rates[0])(jnp.asarray(TWO_LINK))


def test_throw_under_a_transformation_is_explained():
    with pytest.raises(ValueError, match="throw=True needs concrete values"):
        jax.jit(lambda g: jb.solve("two-link", "continuous", g, throw=True).rates)(
            jnp.asarray(TWO_LINK)
        )


# ------------------------------------------------------------ pictures and search results
def test_public_plotting_returns_figures(two):
    fig = jb.plot.snapshots(two)
    assert isinstance(fig, Figure) and fig.axes and "0.864" in fig.axes[0].get_title()
    fig = jb.plot.hand_distance(two)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    failed = jb.solve("two-link", "continuous", [50.0, -40.0])
    with pytest.raises(ValueError, match="did not converge"):
        jb.plot.snapshots(failed)


def test_search_result_is_short_and_exports_records():
    guesses, _, _ = jb.energy_phase_grid(jb.two_link(), 16, energy=(0.5, 30.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = jb.search("two-link", "continuous", guesses)
    text = repr(res)
    assert len(text) < 2000 and "16 guesses" in text and "two-link continuous" in text
    recs = res.to_records()
    assert len(recs) == 16
    names = res.code_names
    assert sum(r["result"] == "successful" for r in recs) == int(np.sum(res.batch.converged))
    assert set(names) <= set(jb.RESULT_NAMES)
    for r in recs:
        assert (r["rates"] is not None) == (r["result"] == "successful")
    fig = jb.plot.search_map(res)
    assert isinstance(fig, Figure) and fig.axes


def test_reports_say_whether_the_gait_verifies(two):
    from jaxbrach.judge.verify import violations

    rep = jb.report(two, strides=1)
    assert rep["verified"] is True and rep["violations"] == []
    assert violations({"max_hand_height": 0.632, "residual": 1e-12}) == [
        "a hand 0.632 m above the ceiling (allowed 1e-08)"
    ]
    assert violations({"residual": float("nan"), "catch_height": -2e-8}) == [
        "symmetry residual nan (allowed 1e-10)",
        "catch height 2e-08 m (allowed 1e-08)",
    ]
    assert violations({"energy_drift": None, "catch_speed": 5e-9}) == []
    failed = jb.report(jb.solve("two-link", "continuous", [50.0, -40.0]))
    assert failed["verified"] is False and failed["violations"] == ["did not converge (no_section)"]
