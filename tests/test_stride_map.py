"""The whole-stride map: located catches, periodicity, derivatives, result codes, the CLI."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.gait.gaits import Gait
from jaxbrach.hybrid import stages
from jaxbrach.infra import stored
from jaxbrach.model.closed_form import point_mass_continuous, point_mass_ricochet
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stride.map import STATUS_OK, _stride_jit, stride_map
from jaxbrach.stride.simulation import simulate_gait

# The published gaits of docs/published-gaits.md: (model, gait, guess, release_deg, fixed rates)
GAITS = {
    "rigid-body": ("continuous", list(published_rates("rigid-body", "continuous")), None, (0,)),
    "two-link": ("continuous", list(published_rates("two-link", "continuous")), None, ()),
    "three-link": ("ricochet", list(published_rates("three-link", "ricochet")), 20.0, ()),
    "five-link": ("ricochet", [13.7, -2.48, 7.93, -1.70, -5.64], 22.3, ()),
}
RECONSTRUCTED = ("rigid-body", "two-link", "three-link")
# closed-form point-mass gaits: no solve needed
POINT_MASS = {"continuous": ([5.0], None), "ricochet": ([7.0], 45.0)}


@pytest.fixture(scope="module")
def solved():
    """Every published gait solved once: name -> (model, gait, rates, release rad, report)."""
    out = {}
    for name, (kind, guess, rel, fix) in GAITS.items():
        model, gait = jb.get_model(name), Gait(kind)
        sol = jb.solve(model, gait, guess, release_deg=rel, fix_rates=fix)
        assert bool(sol.converged), name
        # the symmetric reconstruction (compiles its own programs: not for the five-link)
        report = jb.solution_report(model, gait, sol, strides=1) if name in RECONSTRUCTED else None
        p = np.asarray(sol.params)
        out[name] = (model, gait, p[: model.n], p[model.n] if gait.ricochet else None, report)
    for kind, (rates, rel) in POINT_MASS.items():
        model = jb.point_mass_model()
        out[f"point-mass {kind}"] = (
            model, Gait(kind), np.asarray(rates), None if rel is None else math.radians(rel), None
        )  # fmt: skip
    return out


ALL = list(GAITS) + [f"point-mass {k}" for k in POINT_MASS]


def closed_form_point_mass(model, gait, rates, rel):
    args = (float(model.arm_reach), float(model.total_mass), float(model.g))
    if gait.ricochet:
        return point_mass_ricochet(float(rates[0]), rel, *args)
    return point_mass_continuous(float(rates[0]), *args)


@pytest.mark.parametrize("name", ALL)
def test_published_gait_repeats_with_located_catch(name, solved):
    model, gait, rates, rel, report = solved[name]
    sim = simulate_gait(model, gait, rates, rel, strides=3)
    assert sim.ok and sim.outcome == "periodic"
    assert len(sim.strides) == 3
    e0 = float(model.energy(jnp.asarray(sim.y0)))
    lengths = []
    for s in sim.strides:
        assert s["status"] == "successful" and s["caught"] and not s["missed"] and not s["fell"]
        assert s["periodicity_error"] <= 1e-8, s
        assert s["catch_speed"] <= 1e-8, s
        assert abs(s["energy"] - e0) <= 1e-9 * abs(e0), s
        assert 0.0 <= s["energy_lost"] <= 1e-12 * abs(e0)  # a zero-speed plastic catch
        assert abs(s["energy_jump"]) <= 1e-9 * abs(e0)
        assert s["clearance"] <= 1e-9  # no hand above the ceiling (catch tolerance)
        assert 0 < s["catch_time"] < s["stride_time"]
        lengths.append(s["stride_length"])
    assert np.ptp(lengths) <= 1e-9 and lengths[0] > 0
    if name.startswith("point-mass"):  # closed form: arcs pasted to parabolas
        cf = closed_form_point_mass(model, gait, rates, rel)
        assert lengths[0] == pytest.approx(cf["stride_length"], abs=1e-9)
        assert sim.strides[0]["stride_time"] == pytest.approx(cf["stride_period"], abs=1e-9)
    if report is not None:  # the symmetric reconstruction (catch assumed, not located)
        assert lengths[0] == pytest.approx(report["stride_length"], abs=1e-9)
        assert sim.strides[0]["stride_time"] == pytest.approx(report["stride_period"], abs=1e-9)
        # the catch mirrors the release (ricochet) or is the section (continuous)
        t_rel = report["release_time"] if gait.ricochet else report["section_time"]
        t_catch = report["stride_period"] - t_rel
        assert sim.strides[0]["catch_time"] == pytest.approx(t_catch, abs=1e-9)


@pytest.mark.parametrize("name", ["two-link", "five-link"])
@pytest.mark.parametrize("free", [False, True])
def test_event_kinematics_match_the_chain(name, free):
    """The levers the event conditions use reproduce Chain.points / point_velocity."""
    model = jb.get_model(name)
    y = np.random.default_rng(1).normal(size=2 * model.n + (4 if free else 0))
    kin = stages.Kin.of(model)
    h, vy, vel, pos = stages.swing_hand(kin, jnp.asarray(y), free)
    pts = model.points(jnp.asarray(y), free)
    np.testing.assert_allclose(pos, pts["swing hand"], atol=1e-14)
    np.testing.assert_allclose(vel, model.point_velocity(jnp.asarray(y), "swing hand", free))
    top = max(pts["swing hand"][1], pts["support hand"][1]) if free else pts["swing hand"][1]
    got = stages.free_hand_height(kin, jnp.asarray(y), free, True)
    assert float(got) == pytest.approx(float(top), abs=1e-14)


def test_a_downward_condition_counts_as_an_upward_one():
    """`down_as_up(g)` crosses upwards (diffrax's rule for direction True) exactly where g
    crosses downwards (direction False), for every pair of signs, zeros of both signs and
    NaN included, with g's root and g's Newton step: what lets the peak and the trough,
    the swing back and the section end, be one condition each."""
    vals = np.array([-2.0, -1e-300, -0.0, 0.0, 1e-300, 3.0, np.nan])
    old, new = (a.ravel() for a in np.meshgrid(vals, vals))
    v_old, v_new = np.asarray(stages.down_as_up(old)), np.asarray(stages.down_as_up(new))
    down = (np.sign(old) > 0) & (np.sign(new) <= 0)
    up = (np.sign(v_old) <= 0) & (np.sign(v_new) > 0)
    np.testing.assert_array_equal(up, down)
    g, dg = jax.jvp(stages.down_as_up, (jnp.asarray(0.37),), (jnp.asarray(-1.9),))
    assert float(g) == -0.37 and float(dg) == 1.9  # the Newton step g / g' unchanged
    args = (jnp.asarray(False), jnp.asarray(False), 5.0)
    assert float(stages._either(*args)) == stages._OFF  # neither on: never crosses


def test_one_program_serves_every_gait_of_a_model(solved):
    """Gait kind, release and hold are arrays: no recompilation between them."""
    model = solved["point-mass continuous"][0]
    y = jnp.concatenate([jnp.zeros(1), jnp.asarray([7.0])])
    a = stride_map(model, y, 0.0, ricochet=False)
    # traced here (the jax.jit inside eqx.filter_jit), or loaded as a stored program
    # where the compilation cache is on (`infra.stored`): one program either way
    before = (_stride_jit._cached._cache_size(), len(stored._COMPILED))
    b = stride_map(model, y, 3.0, ricochet=True, release=math.radians(45.0))
    assert (_stride_jit._cached._cache_size(), len(stored._COMPILED)) == before
    assert int(a.status) == int(b.status) == STATUS_OK
    assert float(b.stride_length) > float(a.stride_length) > 0  # flight carries further
    assert float(b.hold) == pytest.approx(3.0 + float(b.stride_length), abs=1e-12)


def test_jacfwd_equals_finite_differences_rigid_body(solved):
    model, _, rates, _, _ = solved["rigid-body"]
    y0 = np.concatenate([np.zeros(model.n), rates])

    def f(y):
        return stride_map(model, y).y

    J = np.asarray(jax.jacfwd(f)(jnp.asarray(y0)))
    h = 1e-5
    Jfd = np.stack(
        [
            (np.asarray(f(y0 + h * e)) - np.asarray(f(y0 - h * e))) / (2 * h)
            for e in np.eye(2 * model.n)
        ],
        axis=1,
    )
    assert np.all(np.isfinite(J))
    assert np.max(np.abs(J - Jfd)) <= 1e-6 * np.max(np.abs(J))
    # the section fixes theta_1 = 0, and the gait is a fixed point: eigenvalue 1 (the family)
    np.testing.assert_allclose(J[0], 0.0, atol=1e-10)
    assert np.min(np.abs(np.linalg.eigvals(J) - 1.0)) <= 1e-6


def test_perturbed_start_gives_codes_not_nans(solved):
    model, _, rates, _, _ = solved["two-link"]
    # faster: the hand rises through the ceiling and is caught there with nonzero speed
    y = np.concatenate([np.zeros(model.n), 1.01 * rates])
    r = jax.tree_util.tree_map(np.asarray, stride_map(model, y))
    assert int(r.status) == STATUS_OK and bool(r.caught) and not bool(r.missed)
    assert r.catch_speed > 1e-3 and abs(r.catch_height) <= 1e-12
    assert np.all(np.isfinite(r.y)) and np.isfinite(r.energy) and r.y[0] == pytest.approx(0.0)
    # slower: the hand peaks below the ceiling: a miss, the swing goes on on the same hold
    y = np.concatenate([np.zeros(model.n), 0.99 * rates])
    r = jax.tree_util.tree_map(np.asarray, stride_map(model, y, 1.0))
    assert int(r.status) == STATUS_OK and bool(r.missed) and not bool(r.caught)
    assert not bool(r.fell) and r.hold == 1.0 and r.stride_length == 0.0
    assert r.phases > 3  # low peaks passed by (restarts), the swing back, then the section
    assert abs(r.y[0]) <= 1e-12 and r.y[model.n] > 0  # on the section again, same direction
    assert np.all(np.isfinite(r.y)) and r.clearance < -1e-3
    assert r.energy == pytest.approx(float(r.energy_start), rel=1e-9)  # no catch, no loss


def test_short_flight_falls(solved):
    model, _, rates, rel, _ = solved["three-link"]
    y = np.concatenate([np.zeros(model.n), 0.99 * rates])
    r = jax.tree_util.tree_map(np.asarray, stride_map(model, y, ricochet=True, release=rel))
    assert int(r.status) == STATUS_OK and bool(r.fell) and not bool(r.caught)
    np.testing.assert_array_equal(r.y, y)  # the input state back, flagged, not NaN
    assert r.hold == 0.0 and not np.isfinite(r.periodicity_error)


def test_cli_simulate(solved, tmp_path, capsys):
    model, gait, _, _, report = solved["two-link"]
    path = tmp_path / "two-link.json"
    jb.save_solution(path, model, gait, report)  # a `solution_report` of the solved gait
    rc = main(["simulate", str(path), "--strides", "2", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    doc = json.loads(out.out)
    assert doc["outcome"] == "periodic" and len(doc["strides"]) == 2
    keys = {"energy", "energy_lost", "catch_speed", "catch_time", "stride_length"}
    keys |= {"periodicity_error", "missed", "fell"}
    for s in doc["strides"]:
        assert keys <= set(s) and s["periodicity_error"] <= 1e-7 and s["missed"] is False
    rc = main(["simulate", str(path), "--strides", "1"])
    out = capsys.readouterr()
    assert rc == 0 and "periodic" in out.out and "{" not in out.out
    rc = main(["simulate", str(tmp_path / "missing.json")])
    out = capsys.readouterr()
    assert rc == 2 and "no such solution file" in out.err and out.out == ""
    assert len(out.err.strip().splitlines()) == 1


def test_event_root_workaround_is_scoped_to_the_stride_map():
    """NewtonFromStepStart (diffrax starts event Newton at the step's end) serves the stride
    map's phases only; the shooting half stride keeps optimistix's own Newton."""
    from jaxbrach.hybrid import phases
    from jaxbrach.hybrid.phases import Integrator

    integ = Integrator()
    assert type(stages.stride_event_root_finder(integ)) is stages.NewtonFromStepStart
    assert type(phases.event_root_finder(integ)) is optx.Newton


@pytest.mark.parametrize("rate", [4.8, 5.0, 7.0])
def test_point_mass_ricochet_catch_is_located_where_its_step_began_on_the_rise(rate, solved):
    """A massless arm's flight catch (the ceiling one arm length along the velocity normal)
    falls through zero after its peak near the apex.  At rates 4.8 and 5 1/s released at
    45 deg the integrator's step holding the catch begins before that peak, where Newton
    from the step's start runs out of the bracket (optimistix clips it back and it stayed
    there: "integrator failed"); it starts at the step's end there.  Each stride is the
    closed form's."""
    model = jb.point_mass_model()
    rel = math.radians(45.0)
    sim = simulate_gait(model, Gait("ricochet"), [rate], rel, strides=1)
    s = sim.strides[0]
    assert s["status"] == "successful" and s["caught"] and not s["missed"], s
    assert s["periodicity_error"] <= 1e-8 and s["catch_speed"] <= 1e-8
    cf = closed_form_point_mass(model, Gait("ricochet"), [rate], rel)
    assert s["stride_length"] == pytest.approx(cf["stride_length"], abs=1e-9)
    assert s["stride_time"] == pytest.approx(cf["stride_period"], abs=1e-9)
    assert s["catch_time"] == pytest.approx(cf["stride_period"] - cf["release_time"], abs=1e-9)
