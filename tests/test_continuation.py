"""Continuation of gait families: pseudo-arclength on the shooting problem (docs/physics.md,
"Continuous contact as the end of a ricochet family").

Every point is checked by an independent evaluation of the shooting residual, not by the
corrector's own report."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.continuation.run import continue_gait, not_reached
from jaxbrach.gait.gaits import Gait
from jaxbrach.gait.shooting import shooting_residual
from jaxbrach.reproduce.published import published_rates

from .pictures import assert_picture

TWO_CONT = tuple(published_rates("two-link", "continuous"))
RIGID = tuple(published_rates("rigid-body", "continuous"))
THREE = (tuple(published_rates("three-link", "ricochet")), 20.0)


def _residual(model, gait, point):
    res, hs = shooting_residual(model, gait, jnp.asarray(point, float))
    return float(np.max(np.abs(np.asarray(res)))), hs


@pytest.fixture(scope="module")
def release_family():
    """The two-link ricochet family of the published continuous gait, followed to its end."""
    return continue_gait(jb.two_link(), Gait("continuous"), TWO_CONT, "release", None)


def test_continuous_gait_starts_a_ricochet_family_whose_flight_grows_from_zero(release_family):
    fam = release_family
    assert fam.gait.ricochet and fam.start_gait.kind == "continuous"
    pts = fam.branch.points
    flights = [p.flight_time for p in pts[:6]]
    assert 0 < flights[0] < 0.01  # the start: a flight of a few ms
    assert all(b > a for a, b in zip(flights, flights[1:]))
    # the zero-flight end is the continuous gait: theta_rel -> theta_1 at its section
    _, hs = _residual(jb.two_link(), Gait("continuous"), TWO_CONT)
    assert abs(pts[0].point[2] - float(hs.y_section[0])) < math.radians(3)
    for p in pts:  # each a converged ricochet gait, checked independently
        r, h = _residual(jb.two_link(), Gait("ricochet"), p.point)
        assert r <= 1e-10 and h.status == jb.RESULTS.successful


def test_the_release_family_folds_and_ends_at_another_continuous_gait(release_family):
    """The first published two-link gait's ricochet family runs to larger release angles,
    turns at a fold (located: the tangent's release component ~0 there, every point of the
    branch below it) and comes back to zero flight at a second continuous gait."""
    br = release_family.branch
    assert len(br.folds) == 1
    fold = br.folds[0].at
    assert abs(fold.tau[-1]) < 1e-6
    assert all(p.param <= fold.param + 1e-9 for p in br.points)
    assert 33 < math.degrees(min(p.param for p in br.points)) and math.degrees(fold.param) < 63
    assert br.ended == "zero_flight"
    end = release_family.end_gait
    assert end is not None and bool(end.converged) and float(end.residual_max) <= 1e-10
    assert np.max(np.abs(np.asarray(end.params) - np.asarray(TWO_CONT))) > 0.5  # another gait
    r, hs = _residual(jb.two_link(), Gait("continuous"), end.params)
    assert r <= 1e-10
    # its section angle is where the branch's release ended
    assert abs(float(hs.y_section[0]) - br.points[-1].point[2]) < math.radians(1.0)
    # 20 degrees is not on it: what `continue --to 20` now adds to the branch's message
    lo, hi = (math.degrees(f(p.param for p in br.points)) for f in (min, max))
    assert not_reached(release_family, 20.0) == (
        f"; release = 20 degrees was not reached: the branch covered {lo:.6g} to {hi:.6g} degrees"
    )


def test_continuing_to_a_release_angle_ends_exactly_there():
    fam = continue_gait(jb.two_link(), Gait("continuous"), TWO_CONT, "release", 50.0)
    br = fam.branch
    assert br.ended == "reached"
    assert br.final.point[2] == pytest.approx(math.radians(50.0), abs=1e-14)
    r, _ = _residual(jb.two_link(), Gait("ricochet"), br.final.point)
    assert r <= 1e-10


def test_dynamic_similarity_along_a_branch_in_g():
    """Continuing the two-link gait in g: at every point the rates are sqrt(g / 9.81) times
    the published ones, and at g/2 they are the published rates / sqrt(2)."""
    model = jb.two_link()
    fam = continue_gait(model, Gait("continuous"), TWO_CONT, "g", 9.81 / 2)
    br = fam.branch
    assert br.ended == "reached" and len(br.points) >= 3
    for p in [*br.points, br.final]:
        g = p.x[-1]
        np.testing.assert_allclose(p.point[:2], np.asarray(TWO_CONT) * math.sqrt(g / 9.81),
                                   rtol=1e-9)  # fmt: skip
    assert br.final.x[-1] == pytest.approx(9.81 / 2, rel=1e-14)
    np.testing.assert_allclose(br.final.point[:2], np.asarray(TWO_CONT) / math.sqrt(2), rtol=1e-9)


def test_a_start_that_is_not_a_gait_is_refused_unless_asked_for(two_file, tmp_path, capsys):
    """A hand-edited two-link start (1.6, 11.7) is corrected by Newton to the gait at
    (1.5505, 11.733): refused as no gait (it was followed as if it were one) in Python and
    on the command line (exit 2, with the solve command); check=False follows from the
    corrected start.  The continuation program is test_dynamic_similarity's (g)."""
    model, few = jb.two_link(), jb.Continuation(max_points=2)
    says = r"Newton moved its start by 4\.9e-02 \(> 1e-06\) to a gait at 1\.55052, 11\.733"
    with pytest.raises(jb.NotAGait, match=says + r".*solve it first \(jaxbrach.solve\)"):
        continue_gait(model, Gait("continuous"), (1.6, 11.7), "g", 9.81 / 2, settings=few)
    fam = continue_gait(model, Gait("continuous"), (1.6, 11.7), "g", 9.81 / 2, settings=few,
                        check=False)  # fmt: skip
    np.testing.assert_allclose(fam.branch.points[0].point, TWO_CONT, rtol=1e-9)
    short = "; g = 4.905 was not reached: the branch covered 9.19185 to 9.81"
    assert fam.branch.message.endswith(short)
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps({**json.loads(two_file.read_text()), "rates": [1.6, 11.7]}))
    capsys.readouterr()
    _bad_input(["continue", str(edited), "--param", "g", "--to", "5", "--max-points", "2"],
               "solve it first (jaxbrach solve two-link --gait continuous --guess 1.6,11.7",
               capsys)  # fmt: skip


def test_natural_parameter_continuation_follows_the_same_family():
    """Natural-parameter steps (g held at each step) give the same family in g as
    pseudo-arclength: rates sqrt(g / 9.81) times the published ones at every point."""
    from jaxbrach.continuation.points import Continuation

    fam = continue_gait(jb.two_link(), Gait("continuous"), TWO_CONT, "g", 9.81 * 1.5,
                        settings=Continuation(method="natural"))  # fmt: skip
    br = fam.branch
    assert br.ended == "reached" and len(br.points) >= 3
    for p in br.points:
        np.testing.assert_allclose(p.point[:2], np.asarray(TWO_CONT) * math.sqrt(p.x[-1] / 9.81),
                                   rtol=1e-9)  # fmt: skip
    steps = np.diff([p.x[-1] for p in br.points])
    assert np.all(steps > 0)  # the parameter moves monotonically
    with pytest.raises(ValueError, match="method"):
        Continuation(method="newton")


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(ds=0.01, ds_min=0.1), "ds_min <= \\|ds\\| <= ds_max"),
        (dict(ds=1.0), "ds_max"),
        (dict(ds_min=0.0), "0 < ds_min"),
        (dict(theta=1.5), "theta"),
        (dict(grow=0.9), "grow"),
        (dict(max_points=0), "max_points"),
        (dict(max_turn_deg=0.0), "max_turn_deg"),
    ],
)
def test_continuation_settings_validate_themselves_when_built(kw, match):
    """Settings that cannot work are refused where they are made, with what is wrong;
    the defaults and a step at the largest bound are accepted."""
    with pytest.raises(ValueError, match=match):
        jb.Continuation(**kw)
    assert jb.Continuation().ds == 0.05 and jb.Continuation(ds=0.4).ds_max == 0.4


def test_rigid_body_family_in_a_held_rate_satisfies_the_residual_at_every_point():
    """The rigid-body continuous gaits form a one-parameter family (one condition, two
    rates): followed in rate 1, every point is a gait."""
    model = jb.rigid_body()
    fam = continue_gait(model, Gait("continuous"), RIGID, "rate:1", 11.0)
    br = fam.branch
    assert br.ended == "reached" and len(br.points) >= 4
    assert br.final.point[0] == pytest.approx(11.0, abs=1e-13)
    for p in [*br.points, br.final]:
        r, h = _residual(model, Gait("continuous"), p.point)
        assert r <= 1e-10 and h.status == jb.RESULTS.successful


def test_three_link_release_from_25_to_20_degrees_reaches_the_published_gait():
    model = jb.three_link()
    sol = jb.solve(model, "ricochet", THREE[0], release_deg=THREE[1])
    up = continue_gait(model, Gait("ricochet"), sol.params, "release", 25.0)
    assert up.branch.ended == "reached"
    start = up.branch.final.point  # a three-link gait at 25 degrees, by continuation
    assert abs(math.degrees(start[3]) - 25.0) < 1e-12
    down = continue_gait(model, Gait("ricochet"), start, "release", 20.0)
    assert down.branch.ended == "reached"
    got = down.branch.final.point[:3]
    np.testing.assert_allclose(got, np.asarray(sol.params)[:3], atol=1e-9)
    np.testing.assert_allclose(got, THREE[0], rtol=2e-6)  # the published six digits


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--param", "torso.mas", "--to", "1"], "unknown parameter 'torso.mas'"),
        (["--param", "g", "--to", "-1"], "g must be"),
        (["--param", "release", "--to", "200"], "(0, 180)"),
        (["--param", "rate:1", "--ds", "-1"], "--ds must be"),
    ],
)
def test_continue_bad_input_exits_2_with_one_line(argv, words, two_file, capsys):
    capsys.readouterr()
    _bad_input(["continue", str(two_file), *argv], words, capsys)


def _bad_input(argv, words, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and words in err and len(err.splitlines()) == 1


@pytest.fixture(scope="module")
def two_file(tmp_path_factory):
    """The published two-link continuous gait as a solution file (by `jaxbrach solve`)."""
    f = tmp_path_factory.mktemp("two") / "two.json"
    assert main(["solve", "two-link", "--gait", "continuous", "--guess",
                 ",".join(map(str, TWO_CONT)), "--save", str(f), "--json"]) == 0  # fmt: skip
    return f


def test_continue_json_keys_and_branch_figure(two_file, tmp_path, capsys):
    f = two_file
    capsys.readouterr()
    out = tmp_path / "out"
    rc = main(["continue", str(f), "--param", "release", "--to", "45", "--json", "--out",
               str(out), "--no-progress", "--save", str(tmp_path / "final.json")])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(doc) >= {"branch", "folds", "branch_points", "ended", "final", "model", "gait",
                        "param_name", "parameters", "end_gait"}  # fmt: skip
    assert doc["ended"] == "reached" and doc["param_name"] == "release"
    assert doc["final"]["release_deg"] == pytest.approx(45.0, abs=1e-10)
    assert doc["final"]["converged"] and doc["final"]["catch_speed"] <= 1e-8
    assert doc["final"]["periodicity_error"] <= 1e-8
    for p in doc["branch"]:
        assert set(p) >= {"param", "rates", "residual", "release_deg", "flight_time"}
        assert p["param"] == pytest.approx(p["release_deg"], abs=1e-12)
    assert_picture(out / "branch.png")
    model, gait, saved = jb.load_solution(tmp_path / "final.json")
    assert gait.ricochet and saved["release_deg"] == pytest.approx(45.0, abs=1e-10)


def test_continue_to_a_zero_flight_end_writes_the_end_gait(two_file, tmp_path, capsys):
    """Without --to the two-link family runs to its zero-flight end (exit 1: no target
    reached); --out writes the continuous gait there as end-gait.json, a solution file that
    loads and solves to the reported rates."""
    capsys.readouterr()
    out = tmp_path / "out"
    rc = main(["continue", str(two_file), "--param", "release", "--json", "--out", str(out),
               "--no-progress", "--no-figures"])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert rc == 1 and doc["ended"] == "zero_flight" and doc["end_gait"]["verified"]
    model, gait, saved = jb.load_solution(out / "end-gait.json")
    assert model.name == "two-link" and gait.kind == "continuous"
    assert saved["rates"] == doc["end_gait"]["rates"]
    sol = jb.solve(model, gait, saved["rates"])
    assert np.allclose(np.asarray(sol.params), saved["rates"], atol=1e-9)


def test_newton_step_test_is_off_where_a_tolerance_is_infinite():
    """rtol = inf with a zero unknown (torso.com = 0, a rate 0) gave inf * 0 = NaN and a
    root that never counted as converged (found by the torso.com continuation)."""
    from jaxbrach.solver.newton import Newton, _step_small

    u, step = jnp.asarray([0.0, 1.0]), jnp.asarray([1e-3, 1e-3])
    assert bool(_step_small(step, u, Newton(rtol=float("inf"), atol=float("inf"))))
    assert not bool(_step_small(step, u, Newton(rtol=1e-11, atol=1e-11)))
    assert bool(_step_small(step * 1e-12, u, Newton(rtol=1e-11, atol=1e-11)))


@pytest.mark.parametrize(
    "name, kind, point, expected",
    [
        ("point-mass", "continuous", None, 1),
        ("rigid-body", "continuous", (*RIGID,), 1),
        ("two-link", "continuous", TWO_CONT, 0),
        ("three-link", "ricochet", (*THREE[0], math.radians(THREE[1])), 1),
        # a continuous three-link gait found by continuation (issue 12): isolated, as the
        # counting argument predicts (3 rates, 3 conditions)
        ("three-link", "continuous", (14.463565, -26.091521, -36.981015), 0),
    ],
)
def test_family_dimension_matches_the_counting_argument(name, kind, point, expected):
    """docs/physics.md, "The symmetry conditions": free variables minus conditions (rigid-body
    continuous: a one-parameter family; two-link continuous: isolated; three-link ricochet: a
    family in theta_rel)."""
    from jaxbrach.stability.family import family_dimension

    model = jb.get_model(name)
    gait = Gait(kind)
    if point is None:  # the point-mass model: every rate is a gait (no conditions)
        point = (3.0,)
    sol = jb.solve(model, gait, point[: model.n], release_deg=THREE[1] if gait.ricochet else None,
                   fix_rates={"rigid-body": (1,), "point-mass": (0,)}.get(name, ()))  # fmt: skip
    assert sol.converged
    dim, sv = family_dimension(model, gait, sol.params)
    assert dim == expected
    rank = gait.n_params(model) - dim
    if rank:  # the counted singular values are clearly nonzero (no marginal rank)
        assert sorted(sv, reverse=True)[rank - 1] > 1e-4 * max(sv)


def test_family_dimension_of_the_two_link_ricochet_family(release_family):
    from jaxbrach.stability.family import family_dimension

    p = release_family.branch.points[len(release_family.branch.points) // 3]
    dim, sv = family_dimension(jb.two_link(), Gait("ricochet"), p.point)
    assert dim == 1 and len(sv) == 2 and min(sv) > 1e-4 * max(sv)


# ------------------------------------------------------------------------------ homotopy
def test_homotopy_two_to_three_link_reaches_the_published_three_link_gait():
    """A two-link ricochet gait at 20 degrees carried to the three-link model (torso.com
    0 -> p_t; docs/physics.md, 'Homotopies between models'): the endpoint is an exact
    three-link gait and it is the published one; the first point is the lifted two-link gait
    itself."""
    from jaxbrach.continuation.homotopy import homotopy

    two = jb.two_link()
    sol = jb.solve(two, "ricochet", (7.7, 7.5), release_deg=20.0)
    assert sol.converged
    h = homotopy(two, Gait("ricochet"), sol.params, "three-link")
    assert h.ended == "reached" and [leg.name for leg in h.legs] == ["torso.com"]
    first = h.legs[0].family.branch.points[0]
    np.testing.assert_allclose(first.point, [*np.asarray(sol.params)[:2], 0.0, math.radians(20)],
                               atol=1e-10)  # fmt: skip
    model, gait, point = h.final
    assert model.parameters() == jb.three_link().parameters()
    r, _ = _residual(jb.three_link(), gait, point)
    assert r <= 1e-10
    np.testing.assert_allclose(point[:3], THREE[0], rtol=2e-6)
    sol3 = h.solution()  # the final gait as a Solution of the three-link model
    assert sol3.converged and sol3.model.name == "three-link" and sol3.gait == gait
    np.testing.assert_allclose(np.asarray(sol3.params), point, atol=1e-9)


def test_homotopy_three_to_five_link_ends_at_an_exact_five_link_gait():
    """Three-link 20 degrees -> five-link through elbow.compliance (from C_START, the start
    being singular at 0): every point of the leg is a gait of its model, the endpoint one
    of the free five-link model, and the leg starts O(C_START) from the lifted gait."""
    from jaxbrach.continuation.homotopy import C_START, homotopy

    three = jb.three_link()
    sol = jb.solve(three, "ricochet", THREE[0], release_deg=THREE[1])
    h = homotopy(three, Gait("ricochet"), sol.params, "five-link")
    assert h.ended == "reached"
    fam = h.legs[0].family
    a, b, c, rel = np.asarray(sol.params)
    first = fam.branch.points[0]
    assert first.x[-1] == pytest.approx(C_START)
    np.testing.assert_allclose(
        first.point, [a, a, b, b, c, rel], atol=5 * C_START * 10
    )  # O(C_START)
    for p in fam.branch.points[:: max(1, len(fam.branch.points) // 6)]:
        r, _ = _residual(fam.model_at(p), Gait("ricochet"), p.point)
        assert r <= 1e-10
    model, gait, point = h.final
    assert float(model.params["elbow.compliance"]) == 1.0
    r, _ = _residual(jb.five_link(), gait, point)
    assert r <= 1e-10


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--to", "five-link", "--release", "190"], "(0, 180)"),
        (["--to", "point-mass"], "no homotopy from two-link to point-mass"),
        (["--to", "three-link", "--via-release", "0"], "(0, 180)"),
    ],
)
def test_homotopy_bad_input_exits_2_with_one_line(argv, words, two_file, capsys):
    capsys.readouterr()
    _bad_input(["homotopy", str(two_file), *argv], words, capsys)


def test_branch_point_detection_and_the_other_direction():
    """At a branch point J_z (c x (c + 1)) has a 2-d kernel; the other branch leaves along
    the kernel vector w-orthogonal to the branch's tangent; a sign change of the bordered
    determinant between two points is a branch point, of the tangent's parameter
    component a fold.  (Checked on a synthetic Jacobian: no family met so far has a real
    branch point; the one a first search reported at torso.com ~ 0.04 was the corrector
    jumping sheets at a non-smooth point, which the distance guard now refuses, and one at
    elbow.compliance ~ 0.047 a sign change across a singular point that no corrector trial
    could locate, now refused too.)"""
    from jaxbrach.continuation.branch import _changes
    from jaxbrach.continuation.corrector import Metric, tangent
    from jaxbrach.continuation.points import Point
    from jaxbrach.continuation.special import other_direction

    rng = np.random.default_rng(0)
    metric = Metric.make(np.ones(4))
    w = np.asarray(metric.weight)
    U, _, Vt = np.linalg.svd(rng.normal(size=(4, 4)))
    J = U[:3, :3] @ np.diag([3.0, 1.0, 0.0]) @ Vt[:3]  # rank 2: a 2-d kernel
    tau, _, _ = tangent(jnp.asarray(J + 1e-9 * Vt[:3]), jnp.asarray(Vt[3]), metric)
    tau = np.asarray(tau)

    def pt(tau, det):
        z = np.zeros(4)
        return Point(z, z, 0.0, 0, 0.1, tau, det, J, 0.0, 0.0, 0.0, 0.0)

    d = other_direction(pt(tau, 0.0), metric)
    np.testing.assert_allclose(J @ d, 0.0, atol=1e-12)  # in the kernel
    assert abs(np.sum(w * d * tau)) < 1e-10  # w-orthogonal to the tangent
    assert np.sum(w * d * d) == pytest.approx(1.0)
    assert _changes(pt(tau, 1.0), pt(tau, -1.0)) == ["branch_point"]
    flipped = tau.copy()
    flipped[-1] *= -1
    assert _changes(pt(tau, 1.0), pt(flipped, 1.0)) == ["fold"]


def _walker_across_a_det_sign_change(trials_converge: bool):
    """A Walker at p (det +1) handed a corrector step q (det -1): a sign change of the
    bordered determinant.  The fake follower's trials between them converge (det linear in
    the arclength: a located branch point) or all fail (nothing between the points)."""
    from jaxbrach.continuation.branch import Walker
    from jaxbrach.continuation.corrector import Metric, Step
    from jaxbrach.continuation.points import Continuation, Point
    from jaxbrach.hybrid.results import RESULTS

    tau = np.array([0.0, 1.0])

    def step(sigma, det, ok=True):
        f = jnp.asarray
        return Step(f([0.0, sigma]), f([0.0]), f(0.0), f(2), RESULTS.successful if ok
                    else RESULTS.newton_failed, f(tau), f(1.0), f(det), f(np.eye(1, 2)),
                    f(0.0), f(0.0), f(0.0), f(0.0))  # fmt: skip

    class Fake:
        metric = Metric.make(np.ones(2))

        def arclength_args(self, p, sigma):
            return np.array([0.0, sigma]), None, None, None

        def call(self, x_pred, *_):
            sigma = float(x_pred[1])
            return step(sigma, 1.0 - 2.0 * sigma / 0.1, ok=trials_converge)

    first = Point(np.zeros(2), np.zeros(1), 0.0, 0, 0.0, tau, 1.0, np.eye(1, 2),
                  0.0, 0.0, 0.0, 0.0)  # fmt: skip
    settings = Continuation(ds=0.1, ds_min=0.01)
    w = Walker(Fake(), first, settings, None, (-np.inf, np.inf), False)
    w._pred = np.array([0.0, 0.1])
    return w, step(0.1, -1.0)


def test_a_det_sign_change_that_cannot_be_located_is_refused_not_reported():
    """A sign change of det [J_z; tau] is a branch point only where the corrector converges
    between the two points (the zero located); where no trial does, the step crossed a
    singular point (a non-smooth end of the family, or a jump to another sheet: the
    continuous five-link compliance branch from the continuous three-link gait has one at
    c = 0.04697, where sigma_min(J_z) falls as sqrt(c* - c)): the step is halved, and
    below ds_min the branch ends there, saying so."""
    w, q = _walker_across_a_det_sign_change(trials_converge=True)
    assert w.accept(q) and len(w.st.bps) == 1 and w.st.bps[0].located
    assert abs(w.st.bps[0].at.det) < 1e-6 and w.st.bps[0].at.param == pytest.approx(0.05)
    w, q = _walker_across_a_det_sign_change(trials_converge=False)
    assert not w.accept(q) and w.st.bps == [] and len(w.st.points) == 1
    assert w.st.ds == pytest.approx(0.05) and not w.done
    for _ in range(3):  # ds 0.025, 0.0125, then 0.00625 < ds_min
        w.accept(q)
    assert w.done and w.ended == "ds_min" and "no corrector trial converges" in w.message


def test_distance_guard_keeps_the_branch_at_a_non_smooth_point():
    """The two-link continuous gait (8.540, -16.066), lifted into the three-link model and
    continued in torso.com (continuous contact), reaches a non-smooth point near
    torso.com = 0.039 (the section's zero crossing grazes and vanishes): there the corrector
    used to jump to another sheet (stride length 0.245 -> 0.138 m in one step).  Now every
    point stays on the sheet (the stride length changes smoothly) and the branch stops
    short of the point, saying why."""
    from jaxbrach.continuation.points import Continuation

    g3 = jb.solve(jb.two_link(), "continuous", (8.54, -16.07))
    three0 = jb.three_link().replace({"torso.com": 0.0})
    fine = Continuation(ds_max=0.05, max_turn_deg=5.0)
    fam = continue_gait(three0, Gait("continuous"), [*np.asarray(g3.params), 0.0], "torso.com",
                        0.06, settings=fine)  # fmt: skip
    br = fam.branch
    assert br.ended == "ds_min" and "section" in br.message  # the crossing grazes there
    L = np.asarray([p.stride_length for p in br.points])
    assert np.max(np.abs(np.diff(L))) < 0.01
    assert 0.035 < br.points[-1].param < 0.045


def test_batched_families_equal_one_at_a_time():
    """`continue_many` (every member's corrector call in one vmapped program per step) gives
    the branches of `continue_gait` one family at a time, point for point."""
    from jaxbrach.continuation.batch import continue_many

    model = jb.rigid_body()
    members = [(model, Gait("continuous"), r) for r in (RIGID, (10.0, -9.9))]
    starts = [jb.solve(model, "continuous", r, fix_rates=(0,)).params for _, _, r in members]
    members = [(m, g, np.asarray(p)) for (m, g, _), p in zip(members, starts)]
    batched = continue_many(members, "rate:1", 11.5)
    for (m, g, p), fam in zip(members, batched):
        one = continue_gait(m, g, p, "rate:1", 11.5)
        assert fam.branch.ended == one.branch.ended == "reached"
        assert len(fam.branch.points) == len(one.branch.points)
        for a, b in zip(fam.branch.points, one.branch.points):
            np.testing.assert_allclose(a.point, b.point, atol=1e-11)
