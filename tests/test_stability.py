"""Floquet multipliers of the stride map (massless arms) and the catch speed of massive hands."""

import dataclasses
import json
import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.gait.gaits import Gait
from jaxbrach.hybrid import phases as ph
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stability.floquet import GaitMap, floquet, lift, section_coordinates
from jaxbrach.stability.multipliers import krein_signs, multiplier_kind
from jaxbrach.stride.catch_speed import catch_speed_fit
from jaxbrach.stride.map import stride_map

from .pictures import assert_picture

# Converged by `jb.solve` (residual <= 1e-12; rate 1 held): the published rigid-body
# continuous gait, a rigid-body ricochet gait at theta_rel = 40 deg, and two more members of
# the continuous family in rate 1 (from `jaxbrach continue --param rate:1`).  The tests
# check that the stride map brings each back (periodicity <= 1e-9): they are its gaits.
RB_CONT = [9.0, -8.946938654016703]
RB_RIC = [9.0, -6.748056055976321]
RB_RIC_REL = math.radians(40.0)
RB_FAMILY = [(10.117121727787653, -10.680286404162441), (11.758076545467935, -13.441831332234132)]
TWO_LINK = list(published_rates("two-link", "continuous"))


@pytest.fixture(scope="module")
def rigid():
    return jb.get_model("rigid-body")


@pytest.fixture(scope="module")
def cont(rigid):
    return floquet(rigid, "continuous", RB_CONT)


@pytest.fixture(scope="module")
def ric(rigid):
    return floquet(rigid, "ricochet", RB_RIC, RB_RIC_REL)


@pytest.fixture(scope="module")
def two_link_fit():
    return floquet(jb.get_model("two-link"), "continuous", TWO_LINK)


def test_lift_and_projection(rigid):
    gm = GaitMap.of(rigid, Gait("continuous"), RB_CONT)

    @jax.jit
    @jax.vmap
    def roundtrip(z):
        y = lift(gm.model, z, gm.energy, gm.sign)
        return y, section_coordinates(gm.model, y), gm.model.energy(y)

    dz = np.random.default_rng(0).normal(scale=0.05, size=(4, 2))
    dz[0] = 0.0
    y, z, e = roundtrip(jnp.asarray(gm.z0 + dz))
    np.testing.assert_allclose(y[0], gm.y0)
    assert np.all(y[:, 0] == 0.0) and np.all(y[:, 2] > 0)  # on the section, the gait's way
    np.testing.assert_allclose(z, gm.z0 + dz, atol=1e-13)
    np.testing.assert_allclose(e, gm.energy, atol=1e-12)


def test_rigid_body_continuous_multipliers(cont):
    assert cont.smooth and cont.kind == "elliptic" and cont.stability == "neutral"
    assert cont.periodicity_error <= 1e-9
    mu = cont.multipliers
    # the measured fact of issue 13 (a finite-difference stride map): -0.709 +- 0.705i
    np.testing.assert_allclose(mu, [-0.709 - 0.705j, -0.709 + 0.705j], atol=1e-3)
    np.testing.assert_allclose(mu, [-0.7092780293 - 0.7049288454j, -0.7092780293 + 0.7049288454j])
    np.testing.assert_allclose(np.abs(mu), 1.0, atol=1e-9)
    assert abs(cont.det - 1) <= 1e-6 and cont.reciprocity_error <= 1e-6
    assert cont.symplectic_error <= 1e-6 and cont.symplectic  # J^T Omega J = Omega
    assert cont.reversibility_error <= 1e-6  # J R J R = I: the rest rule is its own reverse
    assert cont.fd_error <= 1e-5 * np.max(np.abs(cont.jacobian)) and cont.fd_error <= 1e-8
    assert cont.krein == [-1, 1]  # +1 on the multiplier with arg +135.18 deg
    tr = cont.trivial  # the full-state map: 0 (time shift) and a simple 1 (energy)
    assert abs(tr["time_shift_multiplier"]) <= 1e-12 and tr["energy_multiplier_error"] <= 1e-8
    assert repr(cont) == (  # short: the verdict and the multipliers, not J and every field
        "Floquet: rigid-body continuous: elliptic, neutral; multipliers "
        f"[{complex(mu[0]):.6g}, {complex(mu[1]):.6g}]"
    )


def test_continuous_map_symplectic_only_at_the_gait(rigid):
    """Away from the symmetric gait det J != 1 (energy still conserved): the catch moves the
    hold with the state; at the gait (theta_2 = 0 at the catch) the change vanishes."""
    gm = GaitMap.of(rigid, Gait("continuous"), RB_CONT)
    J, _, r = dataclasses.replace(gm, z0=gm.z0 + np.array([0.05, 0.0])).linearize()
    assert abs(np.linalg.det(J) - 1) > 1e-3
    assert float(r.energy) == pytest.approx(gm.energy, abs=1e-9)


def test_rigid_body_ricochet_is_not_symplectic(rigid, ric):
    """Measured: det J != 1 and no reciprocal pairs (the release rule is not the catch
    rule's time reverse); det J = 1 + {Px, h}, Px the flight's horizontal momentum and h the
    new hold, both functions of z (finite differences)."""
    assert ric.smooth and ric.periodicity_error <= 1e-9
    assert ric.fd_error <= 1e-5 * np.max(np.abs(ric.jacobian))
    np.testing.assert_allclose(ric.multipliers, [-0.3039611738, -3.0800825038], rtol=1e-7)
    assert ric.det == pytest.approx(0.9362254934, abs=1e-8)
    assert ric.det == pytest.approx(np.prod(ric.multipliers).real, rel=1e-12)
    assert ric.symplectic is False and ric.krein is None and ric.reciprocity_error > 1e-2
    assert ric.reversibility_error > 1e-2
    assert ric.kind == "hyperbolic" and ric.stability == "unstable"

    gm = GaitMap.of(rigid, Gait("ricochet"), RB_RIC, RB_RIC_REL)
    model = gm.model

    def px_and_hold(z):
        y = lift(model, jnp.asarray(z), gm.energy, gm.sign)
        hold = float(stride_map(model, y, ricochet=True, release=RB_RIC_REL).stride_length)
        t, yr, ok, _ = ph.run_to_event(
            model, False, y, 0.0, ph.cond_release, True, tsit, RB_RIC_REL
        )
        yf = model.release(yr)
        px = float((model.mass_matrix(yf[:4], True) @ yf[4:])[0])
        return np.array([px, hold])

    tsit = ph.Integrator(solver=diffrax.Tsit5(), rtol=1e-13, atol=1e-13)  # quicker to compile
    # h = 1e-4: central differences are ~4e-8 off from truncation and event-location noise
    # (~4e-12 in the hold) alike; at 1e-5 the noise alone is ~4e-7 (measured)
    h = 1e-4
    d = [(px_and_hold(gm.z0 + h * e) - px_and_hold(gm.z0 - h * e)) / (2 * h) for e in np.eye(2)]
    bracket = d[0][0] * d[1][1] - d[1][0] * d[0][1]  # dPx/dtheta2 dh/dp2 - dPx/dp2 dh/dtheta2
    assert ric.det == pytest.approx(1.0 + bracket, abs=1e-7)


def test_two_link_is_not_smooth(two_link_fit):
    f = two_link_fit
    assert f.smooth is False and f.multipliers is None and f.kind is None
    assert "tangential" in f.reason and "simulate" in f.reason
    fit = f.catch_speed_fit
    assert fit["range"] == [1e-6, 1e-4]
    assert all(s is not None for s in fit["catch_speed"])  # every energy-adding start crosses
    assert f.catch_speed_exponent == pytest.approx(0.5, abs=0.05)
    assert fit["fit_residual"] <= 1e-2  # a straight line in log-log over the two decades
    np.testing.assert_allclose(np.asarray(fit["peak_height"]) / fit["eps"], 0.745, rtol=1e-3)
    # the stride map's located catch (its own events) crosses at the same speed
    model, eps = jb.get_model("two-link"), fit["eps"][2]
    y = np.concatenate([np.zeros(2), np.asarray(TWO_LINK) * math.sqrt(1 + eps)])
    r = stride_map(model, y)
    assert bool(r.caught) and float(r.catch_speed) == pytest.approx(fit["catch_speed"][2], rel=1e-8)


def test_energy_removing_perturbations_miss():
    fit = catch_speed_fit(jb.get_model("two-link"), Gait("continuous"), TWO_LINK, eps=[-1e-5])
    assert fit["catch_speed"] == [None] and fit["exponent"] is None


def test_point_mass_has_an_empty_reduced_map():
    f = floquet(jb.point_mass_model(), "continuous", [5.0])
    assert f.smooth and f.multipliers.size == 0 and f.kind == "elliptic" and f.max_abs == 1.0
    assert "0-dimensional" in f.note


def test_classify_and_krein_sign():
    t = 0.7  # the oscillator q' = p, p' = -q over time t: multipliers e^{+-it}
    rot = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
    mu, krein = krein_signs(rot, 1e-6)
    assert dict(zip(np.round(np.angle(mu), 12), krein, strict=True)) == {t: 1, -t: -1}
    assert multiplier_kind(np.exp(1j * np.array([t, -t])), 1e-6) == ("elliptic", "neutral")
    assert multiplier_kind(np.array([-1.0 + 1e-5j, -1.0 - 1e-5j]), 1e-6) == (
        "parabolic",
        "marginal",
    )
    assert multiplier_kind(np.array([2.0, 0.5]), 1e-6) == ("hyperbolic", "unstable")
    assert multiplier_kind(np.array([0.9, 0.5]), 1e-6) == ("hyperbolic", "asymptotically stable")


def _solution_file(tmp_path, model, gait, rates, release_deg=None):
    report = {"rates": rates, "release_deg": release_deg, "converged": True}
    return jb.save_solution(tmp_path / f"{model.name}-{gait}.json", model, Gait(gait), report)


def test_cli_json(rigid, cont, two_link_fit, tmp_path, capsys):
    path = _solution_file(tmp_path, rigid, "continuous", RB_CONT)
    assert main(["stability", path, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"smooth", "multipliers", "max_abs", "kind", "trivial"} <= set(doc)
    assert doc["smooth"] is True and doc["kind"] == "elliptic"
    np.testing.assert_allclose(
        [complex(*m) for m in doc["multipliers"]], cont.multipliers, atol=1e-12
    )
    assert doc["max_abs"] == pytest.approx(1.0, abs=1e-9) and doc["krein"] == [-1, 1]
    path = _solution_file(tmp_path, jb.get_model("two-link"), "continuous", TWO_LINK)
    assert main(["stability", path, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["smooth"] is False and doc["multipliers"] is None and "tangential" in doc["reason"]
    assert doc["catch_speed_exponent"] == pytest.approx(two_link_fit.catch_speed_exponent)


def test_cli_along(rigid, tmp_path, capsys):
    pts = [(9.0, RB_CONT[1]), *RB_FAMILY]
    branch = {
        "model": "rigid-body", "gait": "continuous", "param_name": "rate:1",
        "parameters": rigid.parameters(),
        "branch": [{"param": a, "rates": [a, b]} for a, b in pts],
    }  # fmt: skip
    bpath = tmp_path / "branch.json"
    bpath.write_text(json.dumps(branch))
    rc = main(["stability", "--along", str(bpath), "--out", str(tmp_path), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    along = doc["along"]
    assert [a["param"] for a in along] == [p[0] for p in pts]
    assert [a["kind"] for a in along] == ["elliptic", "elliptic", "hyperbolic"]
    assert all({"param", "multipliers", "kind"} <= set(a) for a in along)
    assert all(a["periodicity_error"] <= 1e-9 for a in along)
    (t,) = doc["transitions"]  # through mu = -1, between the 2nd and 3rd points
    assert t["from"] == "elliptic" and t["to"] == "hyperbolic" and t["at"] == -1.0
    assert 10.117 < t["param"] < 11.758
    assert t["method"] == "linear interpolation of |tr J / 2| - 1" and doc["along_smooth"]
    width = t["between"][1] - t["between"][0]  # the digits it has: a hundredth of the bracket
    assert t["param"] == round(t["param"], -math.floor(math.log10(width / 100)))
    assert_picture(tmp_path / "floquet.png")

    class Followed:  # what `jb.Family` offers floquet_along: its plain-data form
        def to_dict(self):
            return branch

    py = jb.floquet_along(Followed(), fd=False)  # the same programs: nothing new compiled
    assert [a["kind"] for a in py["along"]] == [a["kind"] for a in along]
    np.testing.assert_allclose(
        [a["multipliers"] for a in py["along"]], [a["multipliers"] for a in along], atol=1e-12
    )
    assert py["transitions"][0]["param"] == pytest.approx(t["param"], abs=1e-9)


def test_cli_along_a_branch_without_multipliers_says_why_once(tmp_path, capsys):
    """Massive hands: no point of a branch has multipliers (the map is not smooth at a gait);
    the text says why in one line (it printed a row of '-' a point), the JSON says it too."""
    two = jb.get_model("two-link")
    branch = {"model": "two-link", "gait": "continuous", "param_name": "g",
              "parameters": two.parameters(),
              "branch": [{"param": 9.81, "rates": list(TWO_LINK)}] * 2}  # fmt: skip
    bpath = tmp_path / "branch.json"
    bpath.write_text(json.dumps(branch))
    assert main(["stability", "--along", str(bpath), "--no-progress", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["along_smooth"] is False and "tangential" in doc["along_reason"]
    assert [a["smooth"] for a in doc["along"]] == [False, False] and not doc["transitions"]
    from jaxbrach.cli.stability import _along_text  # the text of the same run, without a rerun

    al = {"smooth": doc["along_smooth"], "reason": doc["along_reason"], "along": doc["along"],
          "param_name": doc["along_param"], "transitions": doc["transitions"]}  # fmt: skip
    assert _along_text(al) == f"along g (2 points): no multipliers: {doc['along_reason']}"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: ["stability", str(d / "missing.json")], "no such solution file"),
        (lambda d: ["stability", _write(d, "x.json", {"a": 1})], "not a jaxbrach solution file"),
        (
            lambda d: ["stability", _write(d, "r.json", _rateless())],
            "field 'rates' must be 2 finite numbers",
        ),
        (lambda d: ["stability", "--along", _write(d, "s.json", _rateless())], "not a branch"),
        (lambda d: ["stability", "--along", _write(d, "b.json", _pointless())], "no 2 rates"),
        (lambda d: ["stability", "--out", str(d)], "give a solution FILE"),
    ],
)
def test_bad_input(make, message, tmp_path, capsys):
    rc = main(make(tmp_path))
    out = capsys.readouterr()
    assert rc == 2 and message in out.err and out.out == ""
    assert len(out.err.strip().splitlines()) == 1


def _write(d, name, doc):
    (d / name).write_text(json.dumps(doc))
    return str(d / name)


def _rateless():
    return {"model": "rigid-body", "gait": "continuous", "rates": [9.0]}


def _pointless():
    return {"model": "rigid-body", "gait": "continuous", "param_name": "rate:1",
            "branch": [{"param": 9.0}]}  # fmt: skip
