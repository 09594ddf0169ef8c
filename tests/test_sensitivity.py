"""Sensitivities of gaits to named parameters (issue 13 item 5): the implicit-function
derivatives against central finite-difference re-solves, exact scaling identities, the
errors, and `solve --sensitivity`.

Compile time: each gait is solved once (module fixtures); the re-solves at p +- h reuse the
same compiled solve (the parameters are arrays, not static), and every sensitivity of a
model and gait is one compiled program whatever names are asked for."""

import json
import math

import equinox as eqx
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.cli import main
from jaxbrach.gait.gaits import Gait
from jaxbrach.gait.shooting import initial_state
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stability.sensitivity import QUANTITIES, _implicit, sensitivity

TWO = tuple(published_rates("two-link", "continuous"))
THREE = (tuple(published_rates("three-link", "ricochet")), 20.0)
TWO_NAMES = ("arm.length", "arm.mass", "arm.com", "arm.inertia", "shoulder.mass", "g")
REL_STEP = 1e-5  # central differences at p (1 +- REL_STEP): truncation and noise ~1e-9
RTOL = 1e-5  # the agreement (measured: ~1e-9)


@eqx.filter_jit
def _energy(model, rates):
    return model.energy(initial_state(model, rates))


def _quantities(model, gait, sol) -> np.ndarray:
    """(period, stride length, energy) of a solved gait, computed here from its half
    stride: 2 t_section, twice the shoulder's x at the section, the mid-swing energy."""
    hs, n = sol.half, model.n
    y = np.asarray(hs.y_section)
    if gait.ricochet:
        x = y[0]  # the free state's base is the shoulder
    else:
        x = float(np.asarray(model.shoulder_lever()) @ np.sin(y[:n]))
    energy = float(_energy(model, sol.params[:n]))
    return np.asarray([2 * float(hs.t_section), 2 * x, energy])


def _fd(model, gait, sol, name, release_deg=None):
    """Central differences of (rates..., period, stride, energy) in `name`: re-solves at
    p +- h from the gait's rates, with the model changed through the parameter API."""
    p = float(model.params[name])
    h = REL_STEP * abs(p)
    out = []
    for v in (p + h, p - h):
        m = model.replace({name: v})
        s = jb.solve(m, gait, np.asarray(sol.params[: model.n]), release_deg=release_deg)
        assert bool(s.converged)
        out.append(np.concatenate([np.asarray(s.params[: model.n]), _quantities(m, gait, s)]))
    return (out[0] - out[1]) / (2 * h)


def _ift(sens, name):
    j = sens.names.index(name)
    return np.concatenate([sens.rates[j], [sens.period[j], sens.stride_length[j], sens.energy[j]]])


@pytest.fixture(scope="module")
def two():
    model, gait = jb.two_link(), Gait("continuous")
    sol = jb.solve(model, gait, TWO)
    assert bool(sol.converged)
    return model, gait, sol, sensitivity(model, gait, sol, TWO_NAMES)


@pytest.fixture(scope="module")
def three():
    model, gait = jb.three_link(), Gait("ricochet")
    sol = jb.solve(model, gait, THREE[0], release_deg=THREE[1])
    assert bool(sol.converged)
    return model, gait, sol, sensitivity(model, gait, sol, ("arm.mass", "torso.com"))


@pytest.mark.parametrize("name", ["arm.mass", "arm.length", "arm.com", "shoulder.mass"])
def test_two_link_equals_finite_differences(two, name):
    model, gait, sol, sens = two
    ift = _ift(sens, name)
    np.testing.assert_allclose(_fd(model, gait, sol, name), ift, rtol=RTOL, atol=0)
    assert np.all(np.abs(ift) > 1e-3)  # every derivative is there to be compared


def test_two_link_values(two):
    model, gait, sol, sens = two
    assert sens.unknowns == ("rate:1", "rate:2") and sens.family_dimension == 0
    assert sens.release is None and 1 < sens.condition < 100
    j = sens.names.index("arm.mass")
    # measured (IFT; finite differences agree to ~1e-9 relative)
    np.testing.assert_allclose(sens.rates[j], [-4.62131006, 4.35145826], rtol=1e-7)
    np.testing.assert_allclose(
        [sens.period[j], sens.stride_length[j], sens.energy[j]],
        [0.05012556, -0.912335446, -22.39519274],
        rtol=1e-7,
    )
    values = [sens.values[q] for q in QUANTITIES]
    np.testing.assert_allclose(values, _quantities(model, gait, sol), rtol=1e-12)
    np.testing.assert_allclose(values, [0.8642383002016, 0.6708838194867, -27.598966127897], 1e-10)


def test_two_link_scaling_identities(two):
    """Exact checks from dimensional analysis.  g: rates scale as sqrt(g), the period as
    1/sqrt(g), the geometry not at all, the energy as g.  Masses: scaling every mass and
    inertia by lambda changes no motion and scales the energy by lambda (Euler's theorem:
    sum p dq/dp = 0 resp. E).  Lengths: scaling lengths and COM offsets by lambda (inertias
    by lambda^2) scales rates as lambda^(-1/2), period lambda^(1/2), stride and energy
    lambda."""
    model, gait, sol, sens = two
    p = {n: float(model.params[n]) for n in sens.names}
    rates, T, L, E = np.asarray(sol.params), *(sens.values[q] for q in QUANTITIES)
    x = np.concatenate([rates, [T, L, E]])
    g = sens.names.index("g")
    np.testing.assert_allclose(_ift(sens, "g") * p["g"], x * [0.5, 0.5, -0.5, 0, 1], atol=1e-9)

    def euler(weights):
        return sum(w * p[n] * _ift(sens, n) for n, w in weights.items())

    masses = {"arm.mass": 1, "arm.inertia": 1, "shoulder.mass": 1}
    np.testing.assert_allclose(euler(masses), x * [0, 0, 0, 0, 1], atol=1e-8)
    lengths = {"arm.length": 1, "arm.com": 1, "arm.inertia": 2}
    np.testing.assert_allclose(euler(lengths), x * [-0.5, -0.5, 0.5, 1, 1], atol=1e-8)
    assert abs(sens.stride_length[g]) < 1e-9


def test_three_link_ricochet_equals_finite_differences(three):
    model, gait, sol, sens = three
    assert sens.unknowns == ("rate:1", "rate:2", "rate:3") and sens.family_dimension == 1
    np.testing.assert_array_equal(sens.release, 0.0)  # held
    for name in sens.names:
        fd = _fd(model, gait, sol, name, release_deg=THREE[1])
        np.testing.assert_allclose(fd, _ift(sens, name), rtol=RTOL, atol=0)
    j = sens.names.index("torso.com")
    np.testing.assert_allclose(sens.rates[j], [21.38285765, -40.85257089, -27.65408149], 1e-7)


def test_three_link_held_rate_has_zero_sensitivity(three):
    """Rate 1 held, the release solved instead: its sensitivity is 0 by definition, and the
    two choices differ by a multiple of the family's tangent (the same for every
    parameter: the differences for two parameters are parallel)."""
    model, gait, sol, held_release = three
    held_rate = sensitivity(model, gait, sol, held_release.names, fix_rates=(0,), free_release=True)
    assert held_rate.unknowns == ("rate:2", "rate:3", "release")
    np.testing.assert_array_equal(held_rate.rates[:, 0], 0.0)
    assert np.all(np.abs(held_rate.release) > 1e-2)
    d = [
        np.append(held_release.rates[j] - held_rate.rates[j], -held_rate.release[j])
        for j in range(2)
    ]
    cos = abs(d[0] @ d[1]) / (np.linalg.norm(d[0]) * np.linalg.norm(d[1]))
    assert cos == pytest.approx(1.0, abs=1e-10)
    assert held_rate.to_dict()["arm.mass"]["release_deg"] == pytest.approx(
        math.degrees(held_rate.release[0]), rel=1e-15
    )


def test_errors_say_why(two):
    model, gait, sol, _ = two
    with pytest.raises(ValueError, match="no parameter 'arm.mas'.*arm.length, arm.mass"):
        sensitivity(model, gait, sol, ["arm.mas"])
    with pytest.raises(ValueError, match="more than once"):
        sensitivity(model, gait, sol, "g,g")
    with pytest.raises(ValueError, match="fix 1 more|free 1 more"):
        sensitivity(model, gait, sol, "g", fix_rates=(0,))
    with pytest.raises(ValueError, match="not a converged gait"):
        sensitivity(model, gait, [1.55, 11.73], "g")  # a guess, not a gait
    # a singular dF/dx (a family not held / a fold): refused with the reason
    Jx = np.asarray([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(ValueError, match="singular.*1-parameter family"):
        _implicit(model, gait, ("rate:1", "rate:2"), Jx, np.ones((2, 1)), 1)
    with pytest.raises(ValueError, match="singular.*not locally unique"):
        _implicit(model, gait, ("rate:1", "rate:2"), Jx, np.ones((2, 1)), 0)


def _run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_json_and_table(two, capsys):
    _, _, _, sens = two
    argv = ["solve", "two-link", "--gait", "continuous", "--guess", "1.55,11.73"]
    argv += ["--strides", "1", "--sensitivity", "arm.mass,g"]
    rc, out, _ = _run([*argv, "--json"], capsys)
    assert rc == 0
    doc = json.loads(out)
    assert list(doc["sensitivity"]) == ["arm.mass", "g"]
    for name, d in doc["sensitivity"].items():
        assert set(d) == {"rates", "release_deg", "period", "stride_length", "energy"}
        assert d["release_deg"] is None
        np.testing.assert_allclose(
            [*d["rates"], d["period"], d["stride_length"], d["energy"]],
            _ift(sens, name),
            rtol=1e-9,
            atol=1e-11,
        )
    # the quantities differentiated are the simulated stride's
    reported = [doc["stride_period"], doc["stride_length"], doc["energy"]]
    np.testing.assert_allclose([sens.values[q] for q in QUANTITIES], reported, rtol=1e-10)
    rc, out, _ = _run(argv, capsys)
    assert rc == 0 and "sensitivity" in out and "d period" in out
    assert "arm.mass" in out and "-4.62131e+00" in out


@pytest.mark.parametrize(
    "names, words",
    [
        ("arm.mass,torso.com", "no parameter 'torso.com'; its parameters: arm.length"),
        ("g,g", "more than once"),
        (",", "no parameter names"),
    ],
)
def test_cli_bad_names_exit_2(names, words, capsys):
    argv = ["solve", "two-link", "--gait", "continuous", "--guess", "1.55,11.73"]
    rc, out, err = _run([*argv, "--sensitivity", names], capsys)
    assert rc == 2 and words in err and out == ""
    assert len(err.strip().splitlines()) == 1
