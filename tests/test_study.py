"""The two-link parameter study (issue 13 item 5): gaits followed over a grid of arm.mass x
arm.com and judged gibbon-like or not (`jaxbrach.continuation.study`), and its figure.

One study on a 3 x 3 grid (the published gait of Fig. 6 as the only seed) serves the tests:
the grid holds the published parameters (its corner, row 2 column 0) and, at 1.4 x the
published arm mass with the COM at 0.6 x its published distance from the shoulder, a
point where the gait's swing hand overshoots the next hold (measured: gibbon score ~0.2,
`hand_path` fails), so that both verdicts are checked against `judge_stride` of
independent solves.
"""

import json

import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.continuation.study import parameter_study, row_compiles
from jaxbrach.continuation.study_result import NOT_REACHED, OUTCOMES
from jaxbrach.judge.gibbon import judge_stride
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stride.reconstruct import simulate_strides
from jaxbrach.viz.study import plot_study

from .pictures import assert_picture

FIG6 = tuple(published_rates("two-link", "continuous"))
SEEDS = {"fig6": ("continuous", FIG6)}
MASS = (1.0, 1.2, 1.4)  # x the published arm mass
COM = (0.6, 0.8, 1.0)  # x the published arm COM (from the shoulder)


def _axes(model, mass=MASS, com=COM):
    m0, c0 = float(model.params["arm.mass"]), float(model.params["arm.com"])
    return {"arm.mass": m0 * np.asarray(mass), "arm.com": c0 * np.asarray(com)}


@pytest.fixture(scope="module")
def study():
    model = jb.two_link()
    before = row_compiles()
    st = parameter_study(model, SEEDS, _axes(model))
    return model, st, row_compiles() - before


def _solve_at(model, st, i, j, guess):
    """An independent solve at row i, column j (jaxbrach.solve, its default settings) and
    the judgement of its simulated stride."""
    m = model.replace({st.names[0]: st.values[0][j], st.names[1]: st.values[1][i]})
    sol = jb.solve(m, "continuous", guess)
    assert sol.converged
    half = sol.half
    rec = simulate_strides(m, sol.gait, np.asarray(sol.params), half.t_release, half.t_section, 1)
    return sol, judge_stride(m, sol.gait, rec)


def test_the_published_gait_is_found_at_the_published_parameters_and_is_gibbon_like(study):
    model, st, _ = study
    i, j = 2, 0
    assert st.values[0][j] == model.params["arm.mass"] and st.base == (
        float(st.values[0][j]),
        float(st.values[1][i]),
    )
    assert st.found[0, i, j] and st.result_name(0, i, j) == "successful"
    sol, judged = _solve_at(model, st, i, j, FIG6)
    np.testing.assert_allclose(st.rates[0, i, j], np.asarray(sol.rates), rtol=0, atol=1e-10)
    assert st.gibbon_like[0, i, j] and judged["gibbon_like"] and st.because[0][i][j] == []
    assert st.score[0, i, j] == pytest.approx(judged["gibbon_score"], rel=1e-9)
    assert OUTCOMES[st.outcome[i, j]] == "gibbon-like" and st.best[i, j] == 0


def test_a_heavy_arm_with_its_com_near_the_shoulder_is_not_gibbon_like(study):
    """At 1.4 x the arm mass and 0.6 x the COM distance the swing hand overshoots."""
    model, st, _ = study
    i, j = 0, 2
    assert st.found[0, i, j]
    sol, judged = _solve_at(model, st, i, j, list(np.round(st.rates[0, i, j], 2)))
    assert not judged["gibbon_like"] and "hand_path" in judged["because"]
    assert not st.gibbon_like[0, i, j] and st.because[0][i][j] == judged["because"]
    assert st.reason[0, i, j] == "hand_path"
    assert st.score[0, i, j] == pytest.approx(judged["gibbon_score"], rel=1e-9)
    assert st.score[0, i, j] < 0.5 and OUTCOMES[st.outcome[i, j]] == "gait, not gibbon-like"


@pytest.mark.parametrize("point", [(1, 1), (0, 2)])
def test_the_batched_study_equals_per_point_solves(study, point):
    """Independent solves (jaxbrach.solve's default integrator and Newton, from the study's
    rates rounded to two decimals) reach the same gaits to 1e-10."""
    model, st, _ = study
    i, j = point
    sol, _ = _solve_at(model, st, i, j, list(np.round(st.rates[0, i, j], 2)))
    np.testing.assert_allclose(st.rates[0, i, j], np.asarray(sol.rates), rtol=0, atol=1e-10)
    assert st.period[0, i, j] == pytest.approx(float(sol.period), abs=1e-10)
    assert st.stride_length[0, i, j] == pytest.approx(float(sol.stride_length), abs=1e-10)


def test_one_compiled_row_program_serves_every_row_and_grid(study):
    """Static shapes: the whole study ran on one compiled program (at most one compile,
    none if an earlier test compiled it), over many calls; another grid of the same row
    length compiles nothing."""
    model, st, compiled = study
    assert compiled <= 1 and row_compiles() >= 1
    assert st.row_calls > len(st.values[1])  # seed, fan-out, rows, repairs: one program
    before = row_compiles()
    other = parameter_study(model, SEEDS, _axes(model, (0.9, 1.0, 1.1), (1.0, 1.05)))
    assert row_compiles() == before
    assert other.outcome.shape == (2, 3) and other.found[0].all()


def test_failures_are_result_codes_and_the_dict_is_json(study):
    _, st, _ = study
    codes = st.result[~st.found]
    assert np.all((codes == NOT_REACHED) | (codes > 0))
    assert np.all(np.isnan(st.rates[~st.found])) and np.all(np.isfinite(st.rates[st.found]))
    doc = json.loads(json.dumps(st.to_dict(), allow_nan=False))
    assert [a["name"] for a in doc["axes"]] == ["arm.mass", "arm.com"]
    pts = doc["seeds"][0]["points"]
    assert len(pts) == 9 and all((p["rates"] is None) == (p["result"] != "successful") for p in pts)
    assert "3 x 3 points" in repr(st)


def test_the_figure(study, tmp_path):
    _, st, _ = study
    fig = plot_study(st)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "gibbon-like" in texts and "fails hand_path" in texts
    assert fig.axes[0].get_xlabel() == "arm.mass (kg)"
    assert fig.axes[0].get_ylabel().startswith("arm.com (m")
    path = plot_study(st, tmp_path / "study.png")
    assert path.endswith("study.png")
    assert_picture(tmp_path / "study.png")


def test_a_solution_is_a_seed_and_failures_stay_codes(study):
    """A `Solution` as the seed (labelled by its gait); a row of three (the compiled
    program's shape) across the fold of the Fig. 6/7 family at 0.709 kg: no gait below it
    (a result code, no numbers), the same gait as the study's at the published mass."""
    model, st, _ = study
    sol = jb.solve(model, "continuous", FIG6)
    other = parameter_study(model, [sol], _axes(model, (0.5, 0.9, 1.0), (1.0,)))
    assert other.seeds[0]["label"] == "continuous #0" and other.found[0, 0].tolist() == [
        False,
        True,
        True,
    ]
    assert other.result_name(0, 0, 0) != "successful" and np.isnan(other.period[0, 0, 0])
    assert OUTCOMES[other.outcome[0, 0]] == "no gait found" and other.best[0, 0] == -1
    np.testing.assert_allclose(other.rates[0, 0, 2], st.rates[0, 2, 0], atol=1e-10)


@pytest.mark.parametrize(
    "axes, match",
    [
        ({"arm.mass": [1.0]}, "exactly two"),
        ({"arm.mass": [1.0], "arm.wing": [1.0]}, "no parameter"),
        ({"arm.mass": [1.0], "arm.com": [0.7]}, "com"),
    ],
)
def test_bad_grids_are_refused(axes, match):
    with pytest.raises(ValueError, match=match):
        parameter_study(jb.two_link(), SEEDS, axes)
