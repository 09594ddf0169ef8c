"""The whole-stride formulation without symmetry (issue 13 item 6): it holds the symmetric
gaits, recovers them from perturbed guesses, differentiates exactly, and its roots pass
the stride map with a located catch."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.asymmetric import shooting as ws
from jaxbrach.asymmetric.newton import solve_whole_stride_batch
from jaxbrach.asymmetric.search import deduplicate, orbit_symmetry, verify
from jaxbrach.gait.gaits import Gait
from jaxbrach.reproduce.published import published_rates

TWO_LINK = published_rates("two-link", "continuous")
THREE_LINK = published_rates("three-link", "ricochet")  # at 20 degrees
REL = math.radians(20.0)


@pytest.fixture(scope="module")
def gaits():
    """The symmetric gaits (symmetric solver) and their whole-stride unknowns z."""
    m2, m3 = jb.get_model("two-link"), jb.get_model("three-link")
    s2 = jb.solve(m2, Gait("continuous"), TWO_LINK)
    s3 = jb.solve(m3, Gait("ricochet"), THREE_LINK, release_deg=20.0)
    assert bool(s2.converged) and bool(s3.converged)
    cont = ws.WholeStride(m2, "continuous")
    t2 = float(s2.half.t_section)
    z2 = ws.from_symmetric(cont, np.asarray(s2.params), t2, t2)
    ric = ws.WholeStride(m3, "ricochet", jnp.asarray(REL))
    free = ws.WholeStride(m3, "ricochet")
    r3 = np.asarray(s3.params)[:3]
    z3 = ws.from_symmetric(ric, r3, float(s3.half.t_release), float(s3.half.t_section))
    return {"cont": (cont, z2), "ric": (ric, z3), "free": (free, z3), "rates3": r3}


@pytest.fixture(scope="module")
def two_link_roots(gaits):
    """The two-link gait perturbed by 1e-3, three ways, and solved (one batch)."""
    problem, z = gaits["cont"]
    return solve_whole_stride_batch(problem, jnp.asarray(_perturbed(z, 3)))


def _perturbed(z, k, seed=0):
    return z + 1e-3 * np.random.default_rng(seed).normal(size=(k, z.size))


def test_counts_and_labels():
    m2, m3 = jb.get_model("two-link"), jb.get_model("three-link")
    cont = ws.WholeStride(m2, "continuous")
    assert (cont.n_unknowns, cont.n_conditions) == (5, 7)  # 2n + 1, 2n + 3
    free = ws.WholeStride(m3, "ricochet")
    assert (free.n_unknowns, free.n_conditions) == (8, 9)  # 2n + 2, 2n + 3
    held = ws.WholeStride(m3, "ricochet", jnp.asarray(REL))
    assert (held.n_unknowns, held.n_conditions) == (8, 10)
    for p in (cont, free, held):
        assert len(ws.unknown_labels(p)) == p.n_unknowns
        assert len(ws.condition_labels(p)) == p.n_conditions
    E, O = ws.parity_basis(free)
    assert (E.shape[1], O.shape[1]) == (5, 3)  # rates, T_p + T_b, T_f | theta_2, theta_3, T_b - T_p


def test_bad_input():
    m3 = jb.get_model("three-link")
    with pytest.raises(ValueError, match="kind"):
        ws.WholeStride(m3, "hop")
    with pytest.raises(ValueError, match="massive hands"):
        ws.WholeStride(jb.get_model("rigid-body"), "continuous")
    with pytest.raises(ValueError, match="ricochet"):
        ws.WholeStride(m3, "continuous", jnp.asarray(REL))
    with pytest.raises(ValueError, match="8 entries"):
        ws.residual(ws.WholeStride(m3, "ricochet"), jnp.zeros(5))


@pytest.mark.parametrize("name", ["cont", "ric", "free"])
def test_residual_vanishes_at_the_symmetric_gait(gaits, name):
    problem, z = gaits[name]
    s = ws.summary(problem, z)
    assert s["residual_max"] <= 1e-10
    assert s["symmetry_error"] == 0.0
    assert np.max(np.abs(np.asarray(ws.mirror(problem, z)) - z)) == 0.0


def test_recovers_the_published_two_link_gait(two_link_roots):
    sol = two_link_roots
    assert np.all(np.asarray(sol.converged))
    assert np.max(np.asarray(sol.residual_max)) <= 1e-10
    v = np.asarray(sol.value)
    # the published rates to their printed digits (13 and 12 decimals)
    np.testing.assert_allclose(v[:, 1], TWO_LINK[0], rtol=0, atol=5e-14)
    np.testing.assert_allclose(v[:, 2], TWO_LINK[1], rtol=0, atol=5e-13)
    assert np.max(np.abs(v[:, 0])) <= 1e-11  # theta_2 = 0 on the section: symmetric
    np.testing.assert_allclose(v[:, 3], v[:, 4], atol=1e-11)  # T_c = T_b


def test_recovers_the_published_three_link_gait(gaits):
    problem, z = gaits["ric"]
    sol = solve_whole_stride_batch(problem, jnp.asarray(_perturbed(z, 2, seed=1)))
    assert np.all(np.asarray(sol.converged))
    assert np.max(np.asarray(sol.residual_max)) <= 1e-10
    v = np.asarray(sol.value)
    np.testing.assert_allclose(v[:, 2:5], np.tile(gaits["rates3"], (2, 1)), atol=1e-8)
    # the published rates are ~1e-6 from the root (docs/published-gaits.md): six digits
    np.testing.assert_allclose(v[:, 2:5], np.tile(THREE_LINK, (2, 1)), rtol=2e-6)
    assert all(float(ws.symmetry_error(problem, u)) <= 1e-9 for u in v)


def test_jacobian_equals_central_differences(gaits):
    problem, z = gaits["cont"]
    J = np.asarray(ws.jacobian(problem, jnp.asarray(z)))
    h = 1e-6

    def r(u):
        return np.asarray(ws.evaluate(problem, jnp.asarray(u))[0])

    fd = np.stack([(r(z + h * e) - r(z - h * e)) / (2 * h) for e in np.eye(z.size)], axis=1)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(J)))
    sv = np.linalg.svd(J, compute_uv=False)
    assert sv[-1] >= 1e-3 * sv[0]  # 7 x 5, full column rank: isolated, overdetermined
    blocks = ws.symmetry_blocks(problem, z)  # the same compiled Jacobian
    assert len(blocks["even"]) == 3 and len(blocks["odd"]) == 2
    assert blocks["odd"][-1] >= 1e-2  # no symmetry-breaking direction


def test_root_passes_the_stride_map(gaits, two_link_roots):
    problem, _ = gaits["cont"]
    roots = np.asarray(two_link_roots.value)
    travelling_back = roots[0] * np.array([-1.0, -1.0, -1.0, 1.0, 1.0])  # P z: same gait
    reps, labels = deduplicate(problem, np.concatenate([roots, [travelling_back]]))
    assert len(reps) == 1 and np.all(labels == 0)  # the mirror image merged too
    s = ws.summary(problem, reps[0])
    (check,) = verify(problem, reps, [s])
    assert check["verified"], check
    assert check["periodicity_error"] <= 1e-8 and check["catch_speed"] <= 1e-8
    orbit = orbit_symmetry(problem, reps[0])
    assert orbit["distance"] <= 1e-9 and orbit["crossings"] == 1
    assert s["stride_length"] == pytest.approx(0.6708838194865968, abs=1e-9)
