"""Perfectly plastic catches (docs/physics.md, "Plastic catches") and `simulate --perturb/--grid`.

Cheap models only: the impulse on random states (small jitted programs; massless arms: the
point mass and the rigid body) and the two-link gait from its published rates (no solve; its
one-stride program, which grids use on CPU; the vmapped grid program only for the point
mass).  The zero-speed catches of the published gaits (every model) are checked in
test_stride_map."""

import json
import math
import zlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.files.solution import json_ready
from jaxbrach.gait.gaits import Gait
from jaxbrach.hybrid import stages
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stride import simulation
from jaxbrach.stride.map import StrideResult
from jaxbrach.stride.perturb import Perturbation
from jaxbrach.stride.simulation import run_outcome, simulate_gait
from jaxbrach.stride.specs import parse_perturbation

from .pictures import assert_picture

TWO_LINK = list(published_rates("two-link", "continuous"))
RIGID_BODY = list(published_rates("rigid-body", "continuous"))


BATCH = 16  # every batch of states padded to this: one compiled program per model and form


@eqx.filter_jit
def _impulses_jit(model, ys, free: bool, holds):
    kin = stages.Kin.of(model)

    def one(y, hold):
        f = free
        if model.has_swing_arm:
            jh = stages.hand_jacobian(kin, y, f)
        else:
            y, f = (y if free else model.release(y)), True
            jh = stages.radial_jacobian(model, y, hold)
        yp, lost = stages.plastic_impulse(model, y, f, jh)
        nq = y.shape[0] // 2
        out = dict(e0=model.energy(y, f), e1=model.energy(yp, f), lost=lost, yp=yp, y=y)
        out.update(v=jh @ yp[nq:], jh=jh, M=model.mass_matrix(y[:nq], f))
        out.update(ke=model.lagrangian_parts(y[:nq], y[nq:], f)[0])
        return out

    return jax.vmap(one)(ys, holds)


def _impulses(model, ys, free: bool, holds=None):
    """For a batch of pre-impact states, as NumPy: energy before (e0) and after (e1), lost,
    the states used (y: massless pinned states released to free coordinates) and after
    (yp), the grabbing point's velocity after (v), Jh, M and the kinetic energy before (ke).
    Massive hands: the swing hand (pinned or free); massless arms: the shoulder's radial
    velocity along the arm to `holds`."""
    ys = np.asarray(ys, float)
    k = ys.shape[0]
    holds = np.zeros(k) if holds is None else np.asarray(holds, float)
    pad = np.concatenate([ys, np.repeat(ys[-1:], BATCH - k, axis=0)])
    hp = np.concatenate([holds, np.repeat(holds[-1:], BATCH - k)])
    out = _impulses_jit(model, pad, free, hp)
    return {key: np.asarray(v)[:k] for key, v in out.items()}


def _random_states(model, free, k, seed):
    rng = np.random.default_rng(seed)
    n = model.n
    ys = rng.normal(size=(k, 2 * n + (4 if free else 0)))
    if free:
        ys[:, 1] = -np.abs(ys[:, 1]) - 0.2  # the shoulder below the ceiling
    return ys, rng.uniform(-0.5, 0.5, size=k)


CASES = [
    ("rigid-body", False),
    ("rigid-body", True),
    ("two-link", False),
    ("two-link", True),
    ("three-link", False),
    ("three-link", True),
]


@pytest.mark.parametrize("name, free", CASES)
def test_plastic_catch_never_adds_energy_and_stops_the_hand(name, free):
    model = jb.get_model(name)
    seed = zlib.crc32(f"{name} {free}".encode())  # not hash(): salted anew in every process
    ys, holds = _random_states(model, free, BATCH, seed=seed)
    r = _impulses(model, ys, free, holds)
    scale = np.maximum(1.0, np.abs(r["e0"]))
    assert np.all(r["lost"] >= 0) and np.all(r["e1"] <= r["e0"] + 1e-13 * scale)
    assert np.median(r["lost"]) > 1e-3  # generic states do lose energy
    np.testing.assert_allclose(r["e0"] - r["e1"], r["lost"], rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(r["v"])) <= 1e-12  # the hand (massive) / radial speed at rest
    nq = ys.shape[1] // 2 + (0 if model.has_swing_arm or free else 2)
    np.testing.assert_array_equal(r["yp"][:, :nq], r["y"][:, :nq])  # positions do not jump


def test_two_link_pinned_catch_arrests_the_chain():
    """Both hands on the ceiling leave the two-link chain no freedom: the plastic catch in
    continuous contact stops every link and takes all the kinetic energy."""
    model = jb.get_model("two-link")
    ys, holds = _random_states(model, False, BATCH, seed=3)
    r = _impulses(model, ys, False, holds)
    assert np.max(np.abs(r["yp"][:, 2:])) <= 1e-9  # (random poses: some near a singular Jh)
    np.testing.assert_allclose(r["lost"], r["ke"], rtol=1e-9)


def test_plastic_catch_is_carnot_and_gauss():
    """Three-link pinned: the energy lost is the kinetic energy of the velocity change
    (Carnot), and the post-impact rates are the admissible ones (hand at rest) closest to
    the pre-impact rates in the mass metric (Gauss): moving along the null space of Jh
    only moves away."""
    model = jb.get_model("three-link")
    ys, holds = _random_states(model, False, BATCH, seed=5)
    r = _impulses(model, ys, False, holds)
    for y, z, e, M, jh in zip(r["y"], r["yp"], r["lost"], r["M"], r["jh"], strict=True):
        d = z[3:] - y[3:]
        assert 0.5 * d @ M @ d == pytest.approx(e, rel=1e-10)
        null = np.linalg.svd(jh)[2][-1]  # Jh is 2 x 3: a one-dimensional null space
        for eps in (1e-3, -1e-3, 0.3):
            w = d + eps * null
            assert 0.5 * w @ M @ w > 0.5 * d @ M @ d


def test_zero_relative_velocity_catch_changes_nothing():
    """Massive hand: rates in the null space of Jh (three-link pinned; two-link free) leave
    the hand at rest: the impulse is zero.  Massless arm: a shoulder moving perpendicular
    to the arm (the rules' placement) has no radial speed."""
    for name, free in (("three-link", False), ("two-link", True)):
        model = jb.get_model(name)
        ys, holds = _random_states(model, free, BATCH, seed=7)
        nq = ys.shape[1] // 2
        for y, jh in zip(ys, _impulses(model, ys, free, holds)["jh"], strict=True):
            y[nq:] = 2.0 * np.linalg.svd(jh)[2][-1]  # the hand's velocity is zero
        r = _impulses(model, ys, free, holds)
        assert np.all(r["lost"] <= 1e-28) and np.max(np.abs(r["yp"] - ys)) <= 1e-14
    pm = jb.point_mass_model()
    # shoulder at (0.2, -0.5), hold at x = 0.2 - 0.5 (arm at 45 deg): tangential velocity
    y = np.array([[0.2, -0.5, 0.0, 0.8, 0.8, 0.0]])
    r = _impulses(pm, y, True, np.array([-0.3]))
    assert r["lost"][0] <= 1e-30 and np.max(np.abs(r["yp"] - y)) <= 1e-15
    # the flight rule places the rigid body's arm along the velocity normal: no radial
    # speed, nothing lost, the pinned state after has the free state's energy
    rb = jb.get_model("rigid-body")
    reach, v = float(rb.arm_reach), np.array([1.1, -0.6])
    gap = -reach * abs(v[0]) / np.linalg.norm(v)  # the shoulder where the catch event fires
    yf = jnp.asarray([0.1, gap, 0.0, 0.4, *v, 0.0, 2.0])
    y_new, hold, speed, lost, y_post = eqx.filter_jit(stages.catch_massless)(rb, yf, True, 1.0)
    assert float(speed) <= 1e-15 and float(lost) <= 1e-30
    assert float(jnp.hypot(yf[0] - hold, yf[1])) == pytest.approx(reach, rel=1e-14)
    assert float(rb.energy(y_new)) == pytest.approx(float(rb.energy(yf, True)), rel=1e-14)


def test_head_on_point_mass_catch_loses_the_radial_kinetic_energy():
    pm = jb.point_mass_model()
    m = float(pm.total_mass)
    sh, hold = np.array([0.25, -0.4]), -0.1
    u = (sh - [hold, 0.0]) / np.linalg.norm(sh - [hold, 0.0])  # arm: hold -> shoulder
    t = np.array([-u[1], u[0]])
    vs = [1.3 * u, -0.7 * u, 0.9 * u + 0.4 * t]  # head-on (both ways) and oblique
    ys = np.array([[*sh, 0.0, *v, 0.0] for v in vs])
    r = _impulses(pm, ys, True, np.full(3, hold))
    v_r = np.array([v @ u for v in vs])
    np.testing.assert_allclose(r["lost"], 0.5 * m * v_r**2, rtol=1e-13)  # by hand
    np.testing.assert_allclose(r["e0"] - r["e1"], 0.5 * m * v_r**2, rtol=1e-12)
    np.testing.assert_allclose(r["yp"][:2, 3:5], 0.0, atol=1e-15)  # head-on: it stops dead
    np.testing.assert_allclose(r["yp"][2, 3:5], 0.4 * t, atol=1e-15)  # oblique: keeps v_t


def test_compliant_elbow_plastic_catch():
    """Five-link elbows at compliance 0.5 (a finite joint inertia in the metric) and 0
    (locked: the joint's relative rate stays 0): energy balance and the hand at rest."""
    base = jb.get_model("five-link")
    for c in (0.5, 0.0):
        model = base.replace({"elbow.compliance": c})
        ys, holds = _random_states(model, True, BATCH, seed=11)
        D = model.joint_rates_matrix(True)
        nq = D.shape[1]
        if c == 0.0:  # locked elbows: rates with no relative elbow rate
            P = np.eye(nq) - D.T @ np.linalg.solve(D @ D.T, D)
            ys[:, nq:] = ys[:, nq:] @ P.T
        r = _impulses(model, ys, True, holds)
        np.testing.assert_allclose(r["e0"] - r["e1"], r["lost"], rtol=1e-10, atol=1e-12)
        assert np.all(r["lost"] > 0) and np.max(np.abs(r["v"])) <= 1e-12
        if c == 0.0:
            assert np.max(np.abs(r["yp"][:, nq:] @ D.T)) <= 1e-12


# --- the whole stride: perturbed gaits --------------------------------------------------


def _two_link(spec, strides):
    model = jb.get_model("two-link")
    p = parse_perturbation(spec, model.n) if spec else None
    return simulate_gait(model, Gait("continuous"), TWO_LINK, None, strides, perturbation=p)


def _energy_balance(sim):
    e, out = sim.energy0, []
    for s in sim.strides:
        out.append(s["energy"] - (e - s["energy_lost"]))
        e = s["energy"]
    return np.max(np.abs(out))


def test_perturbation_specs_scale_the_kinetic_energy():
    model = jb.get_model("two-link")
    rates = np.asarray(TWO_LINK)
    M0 = model.mass_matrix_mid_swing()
    p = parse_perturbation("energy=+1e-3", 2)
    ke0, ke1 = (0.5 * r @ M0 @ r for r in (rates, p.rates(rates)))
    assert ke1 / ke0 - 1 == pytest.approx(1e-3, rel=1e-12)
    q = Perturbation().combine(p).combine(parse_perturbation("rate=2:-0.25", 2))
    np.testing.assert_allclose(q.rates(rates), math.sqrt(1.001) * rates + [0.0, -0.25])
    assert q.specs == ("energy=0.001", "rate=2:-0.25") and q.energy == 1e-3


def test_energy_adding_perturbation_loses_energy_at_plastic_catches():
    sim = _two_link("energy=+1e-3", 3)
    assert sim.ok and sim.outcome == "decaying" and sim.strides_survived == 3
    added = sim.energy0 - _two_link(None, 1).energy0
    assert added == pytest.approx(9.302307748e-3, rel=1e-6)  # 1e-3 of the mid-swing KE
    for s in sim.strides:
        assert s["caught"] and not s["missed"] and s["catch_speed"] > 0.05
        assert s["energy_lost"] > 1e-3 and abs(s["energy_jump"]) <= 1e-12
        assert abs(s["catch_height"]) <= 1e-12  # caught where it crossed the ceiling
    # the first catch takes more than the energy added (the chain is arrested)
    first = sim.strides[0]
    assert first["energy_lost"] == pytest.approx(0.0139791, rel=1e-4)
    assert first["energy_lost"] > added
    assert first["catch_speed"] == pytest.approx(0.150540, rel=1e-4)
    assert _energy_balance(sim) <= 1e-9  # energy after = before - lost, stride by stride
    assert sim.energy_lost == pytest.approx(sum(s["energy_lost"] for s in sim.strides))


def test_catch_speed_grows_as_the_square_root_of_the_perturbation():
    speeds = [_two_link(f"energy={e}", 1).strides[0]["catch_speed"] for e in (1e-3, 1e-5)]
    assert speeds[0] / speeds[1] == pytest.approx(10.0, rel=0.05)


def test_energy_removing_perturbation_misses():
    sim = _two_link("energy=-1e-3", 2)
    assert sim.ok and sim.outcome == "missed" and sim.strides_survived == 0
    assert sim.reason == (
        "the swing hand stopped reaching its hold from the first stride on (2 stride(s) "
        "without a catch); the support hand still holds"
    )
    for s in sim.strides:
        assert s["missed"] and not s["caught"] and not s["fell"]
        assert s["stride_length"] == 0.0 and s["hold"] == 0.0 and s["energy_lost"] == 0.0
        assert s["energy"] == pytest.approx(sim.energy0, rel=1e-11)  # still holding: no loss
        assert s["clearance"] < -1e-4  # the swing hand stays below the ceiling


def test_a_run_that_catches_then_misses_is_missed_not_decaying():
    """rate=1:0.01 on the two-link gait: the first stride catches (losing energy), the
    next ones miss: "missed" (it was "decaying", which says it keeps losing energy)."""
    sim = _two_link("rate=1:0.01", 4)
    caught = [s["caught"] for s in sim.strides]
    assert sim.ok and caught[0] and not any(caught[1:]), caught
    assert sim.strides[0]["energy_lost"] > 0 and sim.outcome == "missed"
    assert "after stride 1's catch (3 stride(s) without a catch)" in sim.reason


def _stride(**kw):
    rec = dict(energy=-1.0, energy_lost=0.0, periodicity_error=1e-3, repeat_error=1e-3)
    rec["catch_speed"] = 0.0
    rec.update(caught=True, missed=False, fell=False, status="successful")
    return {**rec, **kw}


def test_outcomes():
    """The documented criteria (`stride.simulation`): periodic against the gait; missed
    when the last stride caught nothing; bounded without energy lost; settled when the
    last stride repeats its predecessor to 1e-6; decaying otherwise; a fall or a failed
    integration first.  Each with its reason."""
    from jaxbrach.stride.simulation import run_reason

    def check(strides, ok, outcome, *words):
        assert run_outcome(strides, ok) == outcome
        reason = run_reason(strides, outcome)
        assert all(w in reason for w in words), reason

    from jaxbrach.stride.simulation import OUTCOMES
    from jaxbrach.viz.stability_map import OUTCOME_COLOURS

    assert set(OUTCOME_COLOURS) == set(OUTCOMES)  # every outcome has its colour on the map
    miss = _stride(missed=True, caught=False)
    check([_stride(periodicity_error=1e-8)] * 3, True, "periodic", "all 3 stride(s)", "1.0e-08")
    check([_stride(), miss], True, "missed", "after stride 1's catch (1 stride(s) without")
    check([miss, _stride()], True, "bounded", "collisionless", "within 1.0e-03")
    lossy = [_stride(energy_lost=1e-3, catch_speed=0.2), _stride(energy_lost=1e-9)]
    check([*lossy, _stride(repeat_error=5e-7)], True, "settled", "lost 1.00e-03 J", "5.0e-07")
    check([*lossy, _stride(repeat_error=5e-6)], True, "decaying", "over 3 stride(s)", "2.00e-01")
    check([*lossy, _stride(repeat_error=0.0, caught=False)], True, "missed", "after stride 2")
    check([*lossy, _stride(fell=True)], True, "fell", "stride 3 fell")
    check([_stride(status="integrator_failed")], False, "failed", "(integrator_failed)")


@pytest.mark.parametrize("strategy", ["vmap", "map"])
def test_grid_members_stop_on_their_own(monkeypatch, strategy):
    """One member falls (at its first stride), one fails (at its second): both stop,
    flagged; the other runs every stride.  "vmap" steps the padded batch of 4 in one call
    a stride; "map" steps each member that is still going, alone."""
    model = jb.point_mass_model()
    calls = []

    def outcome(y, k):  # member j (start rate 5.1, 5.2, 5.3; the padding: 5.3) at stride k
        j = np.rint((np.asarray(y)[..., 1] - 5.0) * 10).astype(int) - 1
        fell, status = (j == 0) & (k == 0), np.where((j == 1) & (k == 1), 16, 0)
        return fell, status, ~fell & (status == 0)

    def result(ys, holds, fell, status, ok):
        z = np.zeros(np.shape(holds))
        return StrideResult(
            y=ys, hold=holds + np.where(ok, 1.0, 0.0), energy=z, energy_start=z, energy_lost=z,
            energy_jump=z, catch_speed=z, catch_time=z + 1, catch_height=z,
            stride_length=np.where(ok, 1.0, 0.0), stride_time=z + 1, periodicity_error=z,
            clearance=z, energy_drift=z, caught=ok, missed=np.zeros(np.shape(holds), bool),
            fell=fell, status=status, phases=np.full(np.shape(holds), 2),
        )  # fmt: skip

    def fake_batch(model, ys, holds, **kw):
        calls.append(ys.shape)
        return result(ys, holds, *outcome(ys, len(calls) - 1))

    def fake_one(model, y, hold, **kw):
        calls.append(y.shape)
        return result(y, hold, *outcome(y, int(hold)))  # hold: the strides caught so far

    monkeypatch.setattr(simulation, "stride_map_batch", fake_batch)
    monkeypatch.setattr(simulation, "stride_map", fake_one)
    points = [parse_perturbation(f"rate=1:{d}", 1) for d in (0.1, 0.2, 0.3)]
    sims = simulation.simulate_many(
        model, Gait("continuous"), [5.0], None, points, 3, strategy=strategy
    )
    if strategy == "vmap":
        assert calls == [(4, 2)] * 3  # 3 starts padded to one batch of 4, 3 strides
    else:
        assert calls == [(2,)] * 6  # 3 members, then 2 (one fell), then 1 (one failed)
    assert [len(s.strides) for s in sims] == [1, 2, 3]
    assert [s.outcome for s in sims] == ["fell", "failed", "bounded"]
    assert [s.strides_survived for s in sims] == [0, 1, 3] and not sims[1].ok
    np.testing.assert_allclose([s.start[1] for s in sims], [5.1, 5.2, 5.3])
    with pytest.raises(ValueError, match="strategy must be 'auto', 'map' or 'vmap'"):
        simulation.simulate_many(model, Gait("continuous"), [5.0], None, points, 1, strategy="x")


# --- the command line ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def gait_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("plastic") / "two-link.json"
    path.write_text(json.dumps({"model": "two-link", "gait": "continuous", "rates": TWO_LINK}))
    return str(path)


def _run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_grid_equals_one_perturbation_at_a_time(gait_file, tmp_path, capsys):
    argv = ["simulate", gait_file, "--strides", "2", "--json", "--no-progress"]
    grid = ["--grid", "energy=-1e-3:1e-3:2", "--grid", "rate=2:0:0.002:2"]
    rc, out, _ = _run([*argv, *grid, "--out", str(tmp_path)], capsys)
    assert rc == 0
    doc = json.loads(out)
    assert doc["grid"]["shape"] == [2, 2] and len(doc["map"]) == 4
    assert_picture(tmp_path / "stability-map.png")
    for entry in doc["map"]:
        specs = entry["perturbation"]["spec"]
        rc, one, _ = _run([*argv, *(a for s in specs for a in ("--perturb", s))], capsys)
        one = json.loads(one)
        assert rc == 0 and one["outcome"] == entry["outcome"]
        assert one["strides_survived"] == entry["strides_survived"]
        assert one["energy_lost"] == pytest.approx(entry["energy_lost"], rel=1e-8, abs=1e-15)
    outcomes = {tuple(e["perturbation"]["spec"]): e["outcome"] for e in doc["map"]}
    assert outcomes[("energy=-0.001", "rate=2:0.0")] == "missed"  # misses, still holding
    assert outcomes[("energy=0.001", "rate=2:0.0")] == "decaying"
    # a 3-point strip (the same compiled batch of 4) and the readable table
    rc, out, err = _run(["simulate", gait_file, "--strides", "1", "--grid", "energy=-1e-3:1e-3:3"],
                        capsys)  # fmt: skip
    assert rc == 0 and "periodic 1" in out and "grid: points 3/3" in err and "{" not in out


@pytest.mark.parametrize(
    "args, words",
    [
        (["--perturb", "energy"], "expected energy=REL"),
        (["--perturb", "energy=abc"], "must be a number"),
        (["--perturb", "energy=-1.5"], "> -1"),
        (["--perturb", "rate=3:0.1"], "out of range"),
        (["--perturb", "rate=1"], "rate=I:DELTA"),
        (["--perturb", "speed=2"], "expected energy=REL"),
        (["--grid", "energy=0:1"], "expected energy=LO:HI:N"),
        (["--grid", "energy=0:1:0"], "N must be >= 1"),
        (["--grid", "rate=0:0:1:3"], "out of range"),
        (["--grid", "energy=0:1:2", "--grid", "energy=0:1:2"], "given twice"),
        (["--strides", "0"], "--strides must be >= 1"),
        (["--strides", "-2"], "--strides must be >= 1"),
        (["--out", "somewhere"], "give --grid"),
    ],
)
def test_bad_input_exits_2_with_one_line(gait_file, args, words, capsys):
    rc, out, err = _run(["simulate", gait_file, *args], capsys)
    assert rc == 2 and out == "" and words in err
    assert len(err.strip().splitlines()) == 1


def test_a_file_that_is_not_a_solution(tmp_path, capsys):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"model": "two-link", "branch": []}))
    rc, out, err = _run(["simulate", str(path), "--perturb", "energy=1e-3"], capsys)
    assert rc == 2 and out == "" and "not a jaxbrach solution file" in err
    assert len(err.strip().splitlines()) == 1


def test_python_simulate_is_the_command_lines_json(gait_file, capsys):
    """`jb.simulate` and `jb.simulate_grid` give the object `simulate --json` prints (less
    `environment`), from a solution file or from a `Solution`; the start energy included."""
    argv = ["simulate", gait_file, "--strides", "2", "--json", "--no-progress"]
    grid = ["energy=-1e-3:1e-3:2", "rate=2:0:0.002:2"]  # the batch of 4 compiled above
    rc, out, _ = _run([*argv, "--grid", grid[0], "--grid", grid[1]], capsys)
    cli_grid = json.loads(out)
    rc1, out, _ = _run([*argv, "--perturb", "energy=+1e-3"], capsys)
    cli_one = json.loads(out)
    assert rc == rc1 == 0
    for doc in (cli_grid, cli_one):
        doc.pop("environment", None)

    def as_json(doc):
        return json.loads(json.dumps(json_ready(doc), allow_nan=False))

    assert as_json(jb.simulate_grid(gait_file, grid, strides=2)) == cli_grid
    one = jb.simulate(gait_file, "energy=+1e-3", strides=2)
    assert as_json(one) == cli_one
    base = jb.simulate(gait_file, strides=1)
    assert one["energy_start"] - base["energy_start"] == pytest.approx(9.302307748e-3, rel=1e-6)
    assert base["perturbation"] is None and base["outcome"] == "periodic"
    sol = jb.solve("two-link", "continuous", TWO_LINK)  # a Solution: its own rates
    mine = jb.simulate(sol, ["energy=+1e-3"], 2)
    assert mine["rates"] == pytest.approx(np.asarray(sol.params).tolist(), abs=0)
    assert mine["outcome"] == one["outcome"] == "decaying"
    assert mine["energy_lost"] == pytest.approx(one["energy_lost"], rel=1e-6)


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda f: jb.simulate({"rates": TWO_LINK}), TypeError, "a Solution (from jaxbrach.solve)"),
        (lambda f: jb.simulate(f, "energy"), ValueError, "perturb='energy': expected"),
        (lambda f: jb.simulate(f, 1e-3), TypeError, "perturb takes a spec text"),
        (lambda f: jb.simulate(f, strides=0), ValueError, "strides must be a whole number"),
        (lambda f: jb.simulate_grid(f, "energy=0:1"), ValueError, "grid='energy=0:1': expected"),
        (lambda f: jb.simulate_grid(f, []), ValueError, "grid: give at least one axis"),
        (lambda f: jb.simulate_grid(f, ["rate=2:0:1:2"] * 2), ValueError, "grid: rate 2 given"),
    ],
)
def test_python_simulate_refuses_bad_input_by_its_argument(gait_file, call, error, words):
    with pytest.raises(error, match=None) as info:
        call(gait_file)
    assert words in str(info.value)


def test_a_start_that_is_not_a_gait_is_refused_unless_asked_for(gait_file, tmp_path, capsys):
    """One stride from a hand-edited start (1.6, 11.7) does not come back: `jb.simulate`
    refuses it (NotAGait, a ValueError, saying what to do), `check=False` simulates it and
    says it is no gait, as `--start-anyway` does; the published gait is one."""
    from jaxbrach.judge.verify import TOLERANCES
    from jaxbrach.stride.simulation import GAIT_TOL, NotAGait

    assert GAIT_TOL == TOLERANCES["periodicity_error"]
    bad = tmp_path / "edited.json"
    bad.write_text(json.dumps({"model": "two-link", "gait": "continuous", "rates": [1.6, 11.7]}))
    with pytest.raises(ValueError, match="not a gait of the two-link model") as info:
        jb.simulate(bad, strides=1)
    assert isinstance(info.value, NotAGait) and "check=False" in str(info.value)
    with pytest.raises(NotAGait):
        jb.simulate_grid(bad, "energy=0:1e-3:2", strides=1)
    anyway = jb.simulate(bad, strides=1, check=False)
    assert anyway["start_is_gait"] is False
    rc, out, _ = _run(["simulate", str(bad), "--strides", "1", "--start-anyway", "--json"], capsys)
    cli = json.loads(out)
    cli.pop("environment", None)
    assert rc == 0 and cli == json.loads(json.dumps(json_ready(anyway)))
    good = jb.simulate(gait_file, strides=1)
    assert good["start_is_gait"] is True and good["start_gait_error"] <= 1e-9
    with pytest.raises(NotAGait, match="not a gait"):  # and a RuntimeError, as before
        jb.floquet(jb.two_link(), "continuous", [1.6, 11.7])


def test_vmap_strategy_gives_the_map_strategys_grid(tmp_path):
    """The accelerators' default ("vmap": a batch in one vmapped program, every member as
    long as the slowest) and the CPU default ("map": each point through the one-stride
    program) give the same grid: the point mass (the smallest program), 3 points padded to
    a batch of 4 under "vmap", 2 strides."""
    rates = list(published_rates("point-mass", "continuous"))
    path = tmp_path / "point-mass.json"
    path.write_text(json.dumps({"model": "point-mass", "gait": "continuous", "rates": rates}))
    grid = "energy=-1e-3:1e-3:3"
    by = {s: jb.simulate_grid(str(path), grid, strides=2, strategy=s) for s in ("vmap", "map")}
    a, b = by["vmap"]["map"], by["map"]["map"]
    outcomes = ["bounded", "periodic", "bounded"]  # massless arms: no energy lost
    assert [e["outcome"] for e in a] == [e["outcome"] for e in b] == outcomes
    for ea, eb in zip(a, b, strict=True):
        assert ea["strides_caught"] == eb["strides_caught"] == 2
        assert ea["energy_start"] == pytest.approx(eb["energy_start"], rel=1e-14)
        assert ea["energy_lost"] == pytest.approx(eb["energy_lost"], abs=1e-15)
        # the ends agree to the integrator's energy drift (~3e-10 J over the two strides):
        # the two programs round differently, each within the integration error
        assert ea["energy_end"] == pytest.approx(eb["energy_end"], abs=1e-9)
    with pytest.raises(ValueError, match="strategy must be"):
        jb.simulate_grid(str(path), grid, strides=1, strategy="pmap")
