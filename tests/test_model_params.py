"""Named physical parameters: names, validation, derivatives, and the exact embeddings of
docs/physics.md ("Homotopies between models") that start the two-link -> three-link ->
five-link homotopies."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.gait.shooting import shooting_residual
from jaxbrach.reproduce.published import published_rates

NAMES = {  # docs/json.md, "params": `params --json` lists these under "parameters"
    "point-mass": ["arm.length", "mass.mass", "g"],
    "rigid-body": ["arm.length", *[f"body.{f}" for f in ("length", "mass", "com", "inertia")], "g"],
    "two-link": [*[f"arm.{f}" for f in ("length", "mass", "com", "inertia")], "shoulder.mass", "g"],
    "three-link": [
        *[f"{p}.{f}" for p in ("arm", "torso") for f in ("length", "mass", "com", "inertia")],
        "g",
    ],
    "five-link": [
        *[
            f"{p}.{f}"
            for p in ("upper", "forearm", "torso")
            for f in ("length", "mass", "com", "inertia")
        ],
        "elbow.compliance",
        "g",
    ],
}
INTEG = jb.Integrator()
THREE = (list(published_rates("three-link", "ricochet")), 20.0)
FIVE = ([13.7, -2.48, 7.93, -1.70, -5.64], 22.3)
TWO_CONT = list(published_rates("two-link", "continuous"))
TWO_RIC = ([5.9292926, 4.52618269], 35.36)  # a two-link ricochet gait (found by solve)


@pytest.mark.parametrize("name", list(NAMES))
def test_parameter_names(name, capsys):
    assert list(jb.get_model(name).parameters()) == NAMES[name]
    assert main(["params", name, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert list(doc["parameters"]) == NAMES[name]


def test_two_link_parameters_are_the_bare_arm_and_the_torso_mass():
    two, three = jb.two_link(), jb.three_link()
    p2, p3 = two.parameters(), three.parameters()
    for f in ("length", "mass", "com", "inertia"):
        assert p2[f"arm.{f}"] == p3[f"arm.{f}"]
    assert p2["shoulder.mass"] == p3["torso.mass"]


def test_one_entry_per_part_keeps_the_arms_equal():
    model = jb.five_link().replace({"forearm.mass": 0.5, "upper.length": 0.3})
    assert float(model.masses[0]) == float(model.masses[3]) == 0.5
    assert float(model.lengths[1]) == float(model.lengths[2]) == 0.3


@pytest.mark.parametrize(
    "model, item, match",
    [
        ("five-link", {"elbow.compliance": 1.5}, "elbow.compliance must be in \\[0, 1\\]"),
        ("two-link", {"arm.mass": -1.0}, "arm.mass must be > 0"),
        ("three-link", {"torso.com": 0.3}, "torso.com must be at most torso.length"),
        ("three-link", {"g": 0.0}, "g must be > 0"),
        ("rigid-body", {"arm.mass": 1.0}, "no parameter 'arm.mass'.*arm.length"),
        ("two-link", {"torso.com": 0.0}, "no parameter 'torso.com'"),
    ],
)
def test_invalid_parameters_say_what_is_valid(model, item, match, capsys):
    with pytest.raises(ValueError, match=match):
        jb.get_model(model, item)
    ((name, value),) = item.items()
    assert main(["params", model, "--set", f"{name}={value}"]) == 2
    err = capsys.readouterr().err
    assert name in err and "\n" not in err.strip()


def test_set_on_the_command_line_is_recorded_in_solution_files(tmp_path, capsys):
    out = tmp_path / "s.json"
    argv = ["solve", "two-link", "--gait", "continuous", "--guess", "1.55,11.7"]
    rc = main([*argv, "--set", "g=9.0", "--json", "--save", str(out)])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["parameters"]["g"] == 9.0
    model, _, doc = jb.load_solution(out)
    assert model.parameters()["g"] == 9.0 and doc["parameters"]["g"] == 9.0


# ---------------------------------------------------------------- derivatives
def _param_jacobian(model, gait, p):
    """d residual / d params for every named parameter at once (one compile per model)."""

    def f(params):
        return jb.residual(dataclasses.replace(model, params=params), gait, p, INTEG)[0]

    return jax.jit(jax.jacfwd(f))(model.params)


def _central(model, gait, p, name, h):
    v = model.parameters()[name]
    plus, _ = shooting_residual(model.replace({name: v + h}), gait, p, INTEG)
    minus, _ = shooting_residual(model.replace({name: v - h}), gait, p, INTEG)
    return (np.asarray(plus) - np.asarray(minus)) / (2 * h)


@pytest.mark.parametrize(
    "model_name, guess, names",
    [
        ("three-link", THREE, ("torso.com", "arm.mass", "g")),
        ("five-link", FIVE, ("torso.com", "forearm.mass", "elbow.compliance", "g")),
    ],
)
def test_jacfwd_wrt_named_parameters_matches_central_differences(model_name, guess, names):
    model = jb.get_model(model_name)
    if model_name == "five-link":  # off the ends of [0, 1], so that central differences fit
        model = model.replace({"elbow.compliance": 0.6})
    rates, rel = guess
    gait = jb.Gait("ricochet")
    p = jnp.asarray([*(np.asarray(rates) * 1.02), np.radians(rel + 1.0)])  # off the root
    jac = _param_jacobian(model, gait, p)
    for name in names:
        scale = abs(model.parameters()[name])
        fd = _central(model, gait, p, name, 1e-5 * scale)
        ad = np.asarray(jac[name])
        assert np.max(np.abs(ad)) > 1e-3  # the residual does depend on it
        np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))


def test_derivative_wrt_compliance_exists_at_the_locked_end():
    """c = 0 (locked elbows) is regular: jacfwd there equals a one-sided second-order
    difference; the homotopy starts here."""
    model = jb.five_link(compliance=0.0)
    gait = jb.Gait("ricochet")
    a, b, c = THREE[0]
    p = jnp.asarray([a, a * 1.01, b, b, c, np.radians(20.0)])  # a slightly bent elbow rate
    jac = np.asarray(_param_jacobian(model, gait, p)["elbow.compliance"])
    h = 1e-5
    f = [
        np.asarray(shooting_residual(model.replace({"elbow.compliance": k * h}), gait, p)[0])
        for k in range(3)
    ]
    fd = (-3 * f[0] + 4 * f[1] - f[2]) / (2 * h)
    assert np.all(np.isfinite(jac)) and np.max(np.abs(jac)) > 1e-3
    np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(fd)))


# ------------------------------------------------------------ exact embeddings
def _half(model, gait, p):
    res, hs = shooting_residual(model, gait, jnp.asarray(p, float), INTEG)
    return np.asarray(res), hs


@pytest.mark.parametrize("kind", ["continuous", "ricochet"])
def test_two_link_is_three_link_with_torso_hinged_at_its_com(kind):
    """Two-link gait (a, b) lifted to (a, b, 0) in the three-link model with torso.com = 0:
    the same arm motion to 1e-10, a residual <= 1e-10 (docs/physics.md, 'Homotopies between
    models')."""
    two = jb.two_link()
    three = jb.three_link().replace({"torso.com": 0.0})
    if kind == "continuous":
        sol = jb.solve(two, "continuous", TWO_CONT)
    else:
        sol = jb.solve(two, "ricochet", TWO_RIC[0], release_deg=TWO_RIC[1])
    assert sol.converged and float(sol.residual_max) <= 1e-10
    p2 = np.asarray(sol.params)
    p3 = np.concatenate([p2[:2], [0.0], p2[2:]])
    gait = jb.Gait(kind)
    res, hs = _half(three, gait, p3)
    assert np.max(np.abs(res)) <= 1e-10
    y2 = np.asarray(sol.half.y_section)
    y3 = np.asarray(hs.y_section)
    if kind == "continuous":  # (theta1, theta2, theta3, rates)
        arm3 = np.concatenate([y3[:2], y3[3:5]])
        np.testing.assert_allclose(arm3, y2, atol=1e-10, rtol=0)
        np.testing.assert_allclose(y3[[2, 5]], 0.0, atol=1e-12)
    else:  # (x, y, theta1..3, dx, dy, rates)
        arm3 = np.concatenate([y3[:4], y3[5:9]])
        np.testing.assert_allclose(arm3, y2, atol=1e-10, rtol=0)
    np.testing.assert_allclose(float(hs.t_section), float(sol.half.t_section), atol=1e-10)


def test_three_link_is_five_link_with_locked_elbows():
    """The three-link ricochet gait (a, b, c) lifted to (a, a, b, b, c) in the five-link
    model with elbow.compliance = 0: the same motion to 1e-10, a residual <= 1e-10."""
    sol = jb.solve(jb.three_link(), "ricochet", THREE[0], release_deg=THREE[1])
    assert sol.converged
    a, b, c, rel = np.asarray(sol.params)
    five = jb.five_link(compliance=0.0)
    res, hs = _half(five, jb.Gait("ricochet"), [a, a, b, b, c, rel])
    assert np.max(np.abs(res)) <= 1e-10
    y3, y5 = np.asarray(sol.half.y_section), np.asarray(hs.y_section)
    # five-link flight state (x, y, th1..th5, dx, dy, rates1..5) -> three-link's
    pick = [0, 1, 2, 4, 6, 7, 8, 9, 11, 13]
    np.testing.assert_allclose(y5[pick], y3, atol=1e-10, rtol=0)
    np.testing.assert_allclose(y5[3] - y5[2], 0.0, atol=1e-12)  # the elbows stay straight
    np.testing.assert_allclose(float(hs.t_section), float(sol.half.t_section), atol=1e-10)


def test_compliance_one_is_the_free_five_link_model():
    """c = 1 gives the five-link equations exactly (J = 0): the same residual as a chain
    built without any elbow inertia."""
    free = jb.Chain.build(
        "five-link",
        [jb.upper_arm_link(), jb.forearm_link()],
        torso=jb.torso_link(),
        joint_names=("elbow", "hand"),
    )
    p = jnp.asarray([*FIVE[0], np.radians(FIVE[1])])
    r1, _ = _half(jb.five_link(), jb.Gait("ricochet"), p)
    r2, _ = _half(free, jb.Gait("ricochet"), p)
    np.testing.assert_allclose(r1, r2, atol=1e-10, rtol=0)


def test_energy_includes_the_elbow_inertia():
    """With 0 < c < 1 the relative-rotation inertia stores 1/2 J (rate difference)^2 per
    elbow, and energy is conserved along the swing."""
    model = jb.five_link(compliance=0.5)
    J, _ = model.joint_inertia()
    y = jnp.asarray([0, 0, 0, 0, 0, 1.0, 2.0, 0.5, 0.5, 0.3])
    e_half = float(model.energy(y))
    e_free = float(jb.five_link().energy(y))
    assert e_half - e_free == pytest.approx(0.5 * float(J) * 1.0**2, rel=1e-12)


@pytest.mark.parametrize("s", [0.25, 4.0])
def test_dynamic_similarity_in_g(s, capsys):
    """g scaled by s: the same gait with rates scaled by sqrt(s) (--set g=...)."""
    g = 9.81 * s
    guess = ",".join(str(r * np.sqrt(s)) for r in TWO_CONT)
    argv = ["solve", "two-link", "--gait", "continuous", "--guess", guess, "--json"]
    assert main([*argv, "--set", f"g={g}"]) == 0
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(doc["rates"], np.sqrt(s) * np.asarray(TWO_CONT), rtol=1e-11)
    base = jb.solve(jb.two_link(), "continuous", TWO_CONT)
    assert doc["section_time"] == pytest.approx(float(base.half.t_section) / np.sqrt(s), rel=1e-11)
    scaled = jb.solve(
        jb.three_link().replace({"g": g}),
        "ricochet",
        np.sqrt(s) * np.asarray(THREE[0]),
        release_deg=THREE[1],
    )
    ref = jb.solve(jb.three_link(), "ricochet", THREE[0], release_deg=THREE[1])
    np.testing.assert_allclose(
        np.asarray(scaled.params[:3]), np.sqrt(s) * np.asarray(ref.params[:3]), rtol=1e-9
    )


def test_materialized_is_the_same_chain_and_never_stale():
    """`materialized()` (the derived arrays computed once per trace) changes no number, no
    hash, no equality; a later change of params (replace, tree_at) is never read stale."""
    import equinox as eqx

    model = jb.five_link()
    mat = model.materialized()
    assert mat.derived is not None and model.derived is None
    assert mat.materialized() is mat

    def static(m):  # the part of a chain that jit hashes
        return eqx.filter(m, eqx.is_array, inverse=True)

    assert hash(static(mat)) == hash(static(model)) and static(model) == static(jb.five_link())
    assert mat.anonymous().derived is mat.derived
    y = jnp.asarray([0.1, -0.2, 0.3, 0.05, -0.1, 1.0, -2.0, 0.5, 0.3, -0.4])
    for free in (False, True):
        yy = jnp.concatenate([jnp.asarray([0.2, -0.5]), y[:5], jnp.asarray([1.0, 0.5]), y[5:]])
        s = yy if free else y
        nq = s.shape[0] // 2
        for name in ("accelerations", "lagrangian_parts"):
            a = getattr(model, name)(s[:nq], s[nq:], free)
            b = getattr(mat, name)(s[:nq], s[nq:], free)
            assert all(np.array_equal(u, v) for u, v in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
        assert np.array_equal(model.mass_matrix(s[:nq], free), mat.mass_matrix(s[:nq], free))
    pts, mpts = model.points(y), mat.points(y)
    assert all(np.array_equal(pts[k], mpts[k]) for k in pts)
    longer = {**model.params, "upper.length": model.params["upper.length"] * 1.5}
    for stale in (
        eqx.tree_at(lambda m: m.params, mat, longer),
        dataclasses.replace(mat, params=longer),
        mat.replace({"upper.length": longer["upper.length"]}),
    ):
        assert np.array_equal(stale.lengths, model.replace(longer).lengths)
        assert not np.array_equal(stale.lengths, mat.lengths)
        assert np.array_equal(stale.mass_matrix(y[:5]), model.replace(longer).mass_matrix(y[:5]))

    @jax.jit
    def traced(m):  # a materialized chain through a jit boundary recomputes (new tracers)
        return m.materialized().lengths, m.total_mass

    np.testing.assert_array_equal(traced(mat)[0], model.lengths)


def test_elbow_form_is_chosen_from_a_known_compliance_and_never_stale(monkeypatch):
    """A compliance held fixed compiles one elbow form (direct at c >= 0.05, Schur below);
    an unknown or traced compliance keeps the cond; `replace` re-derives the form; and the
    forms give the same residual (the chosen one bit for bit the cond's)."""
    import equinox as eqx

    from jaxbrach.solver import solve as solve_module

    seen = []

    def spy(problem, *args):  # records the solve's program model, compiles nothing
        seen.append(problem.model.elbow_form)
        raise InterruptedError

    monkeypatch.setattr(solve_module, "solve_problem", spy)
    for c, form in ((1.0, "direct"), (0.05, "direct"), (0.01, "schur"), (0.0, "schur")):
        with pytest.raises(InterruptedError):
            jb.solve(jb.five_link(compliance=c), "ricochet", FIVE[0], release_deg=FIVE[1])
        assert seen[-1] == form
    model = jb.five_link()
    assert model.elbow_form == "cond" and jb.two_link().with_known_compliance().elbow_form == "cond"
    known = model.with_known_compliance()
    assert known.elbow_form == "direct" and known.anonymous().elbow_form == "direct"
    assert known.replace({"elbow.compliance": 0.01}).elbow_form == "schur"
    assert (
        known.replace({"elbow.compliance": 0.01}).replace({"elbow.compliance": 0.6}).elbow_form
        == "direct"
    )
    assert model.replace({"elbow.compliance": 0.01}).elbow_form == "cond"  # cond stays cond
    with pytest.raises(ValueError, match="direct elbow form"):
        model.replace({"elbow.compliance": 0.01}).with_elbow_form("direct")
    with pytest.raises(ValueError, match="elbow_form"):
        model.with_elbow_form("inline")
    # an unknown compliance keeps the cond, however the problem's model was prepared
    gait = jb.Gait("ricochet")
    unknowns = ("rate:1", "rate:2", "rate:3", "rate:4", "elbow.compliance")
    assert known.with_known_compliance(unknowns).elbow_form == "cond"
    problem = jb.ShootingProblem(known, gait, unknowns)
    placed, _ = problem.place(jnp.asarray([*FIVE[0][:4], 0.3]), jnp.zeros(6))
    assert placed.elbow_form == "cond"
    forms = []  # a traced compliance keeps the cond
    eqx.filter_eval_shape(lambda m: forms.append(m.with_known_compliance().elbow_form), known)
    assert forms == ["cond"]
    # the same residual: the chosen form bit for bit, the other valid one to 1e-12
    p = jnp.asarray([*FIVE[0], np.radians(FIVE[1])])
    for c, chosen, other in ((0.6, "direct", "schur"), (0.01, "schur", None)):
        cond = model.anonymous().replace({"elbow.compliance": c})
        ref, _ = _half(cond, gait, p)
        assert cond.with_known_compliance().elbow_form == chosen
        np.testing.assert_array_equal(_half(cond.with_elbow_form(chosen), gait, p)[0], ref)
        if other is not None:
            res, _ = _half(cond.with_elbow_form(other), gait, p)
            np.testing.assert_allclose(res, ref, atol=1e-12, rtol=0)
