"""Dynamics: mass matrix, autodiff of the Lagrangian, energy, momentum, equilibrium."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.hybrid.phases import Integrator, run_to_time

from .conftest import MODEL_NAMES

TIGHT = Integrator(solver=diffrax.Dopri8(), rtol=1e-13, atol=1e-13, max_steps=20000)


def seven_link():
    arm = [
        jb.upper_arm_link(),
        jb.glue("forearm", jb.segment("forearm")),
        jb.glue("hand", jb.segment("hand")),
    ]
    return jb.custom_chain(
        "seven-link", arm, torso=jb.torso_link(), joint_names=["elbow", "wrist", "hand"]
    )


def models():
    return [jb.get_model(n) for n in MODEL_NAMES] + [seven_link()]


def random_state(model, free, seed=0):
    rng = np.random.default_rng(seed)
    nq = model.n + (2 if free else 0)
    q = rng.uniform(-2, 2, nq)
    dq = rng.uniform(-3, 3, nq)
    if free:  # frozen (non-DOF) links carry no rate in flight
        dq[2:] *= np.asarray(model.flight_dof, float)
    return jnp.asarray(q), jnp.asarray(dq)


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
@pytest.mark.parametrize("free", [False, True], ids=["pinned", "free"])
def test_mass_matrix_spd(model, free):
    mass_matrix = jax.jit(lambda q: model.mass_matrix(q, free))  # one program, not eager ops
    for seed in range(3):
        q, _ = random_state(model, free, seed)
        M = np.asarray(mass_matrix(q))
        np.testing.assert_allclose(M, M.T, atol=1e-15)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
@pytest.mark.parametrize("free", [False, True], ids=["pinned", "free"])
def test_unrolled_cholesky_solves_the_mass_matrix(model, free):
    """The unrolled Cholesky (the search's mass solve): backward error at rounding level and
    the LAPACK answer to within the condition number."""
    from jaxbrach.model.chain import solve_spd

    @jax.jit  # one program (eager, each operation is one: ~10x slower)
    def both(q, dq):
        return (
            model.mass_matrix(q, free),
            model.forces(q, dq, free),
            model.accelerations(q, dq, free, "unrolled"),
            model.accelerations(q, dq, free, "lapack"),
        )

    for seed in range(3):
        M, f, x, ref = map(np.asarray, both(*random_state(model, free, seed)))
        assert np.linalg.norm(M @ x - f) <= 1e-14 * np.linalg.norm(M, 2) * np.linalg.norm(x)
        np.testing.assert_allclose(ref, np.linalg.solve(M, f), rtol=1e-12, atol=1e-12)
        err = np.linalg.norm(x - ref) / np.linalg.norm(ref)
        assert err <= 1e-15 * np.linalg.cond(M) * 10
    # beyond the unrolled size the LAPACK path is used, with the same answer
    rng = np.random.default_rng(1)
    A = rng.normal(size=(14, 14))
    A = A @ A.T + 14 * np.eye(14)
    b = rng.normal(size=14)
    np.testing.assert_allclose(solve_spd(jnp.asarray(A), jnp.asarray(b)), np.linalg.solve(A, b))


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
@pytest.mark.parametrize("free", [False, True], ids=["pinned", "free"])
def test_lagrangian_autodiff_matches_closed_form(model, free):
    """M = d2L/ddq2 and M ddq = dL/dq - (d2L/ddq dq) dq, from the position-level energies."""

    def lag(q, dq):
        T, V = model.lagrangian_parts(q, dq, free)
        return T - V

    @jax.jit  # one program (eager, each operation is one: ~10x slower)
    def both(q, dq):
        M_ad = jax.hessian(lag, argnums=1)(q, dq)
        rhs_ad = (
            jax.grad(lag, argnums=0)(q, dq)
            - jax.jacfwd(jax.grad(lag, argnums=1), argnums=0)(q, dq) @ dq
        )
        return M_ad, rhs_ad, model.mass_matrix(q, free), model.forces(q, dq, free)

    M_ad, rhs_ad, M, f = map(np.asarray, both(*random_state(model, free, seed=3)))
    if free:  # frozen links: the closed form puts a unit diagonal there
        keep = np.concatenate([[True, True], model.flight_dof])
        M_ad, rhs_ad = M_ad[np.ix_(keep, keep)], rhs_ad[keep]
        M, f = M[np.ix_(keep, keep)], f[keep]
    np.testing.assert_allclose(M, M_ad, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(f, rhs_ad, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("model", models(), ids=lambda m: m.name)
@pytest.mark.parametrize("free", [False, True], ids=["pinned", "free"])
def test_energy_conserved(model, free):
    q, dq = random_state(model, free, seed=5)
    y0 = jnp.concatenate([q, dq])
    ts = jnp.linspace(0.0, 1.0, 21)
    sol = run_to_time(model, free, y0, 0.0, 1.0, TIGHT, diffrax.SaveAt(ts=ts))
    assert sol.result == diffrax.RESULTS.successful
    E = np.asarray(jax.jit(jax.vmap(lambda y: model.energy(y, free)))(sol.ys))
    scale = max(abs(E[0]), float(jnp.sum(model.masses) + model.shoulder_mass) * 9.81 * 0.1)
    assert np.max(np.abs(E - E[0])) / scale <= 1e-10


@pytest.mark.parametrize("name", ["two-link", "five-link"])
def test_free_fall_momentum(name):
    model = jb.get_model(name)
    q, dq = random_state(model, True, seed=7)
    y0 = jnp.concatenate([q, dq])
    ts = jnp.linspace(0.0, 0.8, 9)
    sol = run_to_time(model, True, y0, 0.0, 0.8, TIGHT, diffrax.SaveAt(ts=ts))

    def momentum(y):
        n = model.n
        K, b = model._frame(True)
        theta, dtheta = y[2 : n + 2], y[n + 4 :]
        mt = model.total_mass
        return jnp.stack(
            [
                mt * y[n + 2] + jnp.sum(b * jnp.cos(theta) * dtheta),
                mt * y[n + 3] + jnp.sum(b * jnp.sin(theta) * dtheta),
            ]
        )

    P = np.asarray(jax.jit(jax.vmap(momentum))(sol.ys))
    mg = float(model.total_mass) * 9.81
    np.testing.assert_allclose(P[:, 0], P[0, 0], atol=1e-10)
    np.testing.assert_allclose(P[:, 1], P[0, 1] - mg * np.asarray(ts), atol=1e-10)


def test_pinned_two_link_at_rest_stays():
    model = jb.two_link()
    y0 = jnp.zeros(4)
    sol = run_to_time(model, False, y0, 0.0, 2.0, TIGHT)
    np.testing.assert_array_equal(np.asarray(sol.ys[-1]), 0.0)


def test_release_reset_is_continuous():
    """The free state at release has the same energy and point positions as the pinned one."""
    model = jb.five_link()
    q, dq = random_state(model, False, seed=11)
    y = jnp.concatenate([q, dq])
    yf = model.release(y)
    assert float(model.energy(yf, True)) == pytest.approx(float(model.energy(y)), rel=1e-13)
    p0, p1 = model.points(y), model.points(yf, True)
    for k in p0:
        np.testing.assert_allclose(p1[k], p0[k], atol=1e-14)
    v0 = model.point_velocity(y, "swing hand")
    v1 = model.point_velocity(yf, "swing hand", True)
    np.testing.assert_allclose(v1, v0, atol=1e-13)
