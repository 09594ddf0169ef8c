"""Property tests (hypothesis) over random valid chains and states: the hand swap with the
mirror is an involution, mass matrices are symmetric positive definite, a half stride
conserves energy, the mirror image's residual is the mirrored residual, and deduplication
is idempotent and independent of order.  The chains' parameters are arrays, so each model
structure compiles once for all examples."""

import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import jaxbrach as jb
from jaxbrach.gait.gaits import Gait
from jaxbrach.gait.shooting import initial_state, shooting_residual
from jaxbrach.gait.symmetry import apply_sm, wrap
from jaxbrach.searcher.dedup import deduplicate

SETTINGS = settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
SCALE = st.floats(0.6, 1.6)
MODELS = ("two-link", "three-link", "five-link")


def _scaled(name: str, factors) -> jb.Chain:
    """An embedded model with each mass and length parameter scaled (a valid chain)."""
    model = jb.get_model(name)
    params = model.parameters()
    keys = [k for k in params if k.endswith((".mass", ".length"))]
    vals = {k: params[k] * f for k, f in zip(keys, factors, strict=False)}
    for k, f in zip(keys, factors, strict=False):  # a COM moves with its segment's length
        com = k.replace(".length", ".com")
        if k.endswith(".length") and com in params:
            vals[com] = params[com] * f
    return model.replace(vals)


@SETTINGS
@given(
    name=st.sampled_from(MODELS),
    factors=st.lists(SCALE, min_size=8, max_size=8),
    seed=st.integers(0, 2**31 - 1),
)
def test_sm_is_an_involution_and_mass_matrices_are_spd(name, factors, seed):
    model = _scaled(name, factors)
    rng = np.random.default_rng(seed)
    theta, dtheta = rng.uniform(-np.pi, np.pi, model.n), rng.normal(0, 5, model.n)
    th2, dth2 = apply_sm(model, *apply_sm(model, theta, dtheta))
    np.testing.assert_allclose(np.asarray(wrap(th2 - theta)), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(dth2), dtheta, atol=1e-12)
    for free, q in ((False, theta), (True, np.concatenate([rng.normal(size=2), theta]))):
        M = np.asarray(model.mass_matrix(jnp.asarray(q), free))
        np.testing.assert_allclose(M, M.T, atol=1e-12 * np.max(np.abs(M)))
        assert np.min(np.linalg.eigvalsh(M)) > 0


@SETTINGS
@given(
    factors=st.lists(SCALE, min_size=4, max_size=4),
    rates=st.tuples(st.floats(0.5, 6.0), st.floats(4.0, 14.0)),
    sign=st.sampled_from((-1.0, 1.0)),
)
def test_half_stride_conserves_energy_and_mirrors(factors, rates, sign):
    model = _scaled("two-link", factors)
    gait = Gait("continuous")
    r = jnp.asarray([sign * rates[0], rates[1]])  # theta_1's rate away from 0 (the section)
    res, hs = shooting_residual(model, gait, r, jb.precise())
    assume(bool(hs.status == jb.RESULTS.successful))  # the section is reached
    e0 = float(model.energy(initial_state(model, r)))
    e1 = float(model.energy(hs.y_section))
    assert abs(e1 - e0) <= 1e-9 * max(1.0, abs(e0))
    # the mirror image (every rate negated) is the mirrored motion: its residual is -residual
    res_m, hs_m = shooting_residual(model, gait, -r, jb.precise())
    assert bool(hs_m.status == jb.RESULTS.successful)
    assert abs(float(hs_m.t_section) - float(hs.t_section)) <= 1e-9
    np.testing.assert_allclose(np.asarray(res_m), -np.asarray(res), atol=1e-8)


@SETTINGS
@given(
    centres=st.lists(
        st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=1, max_size=6, unique=True
    ),
    copies=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
)
def test_deduplication_is_idempotent_and_order_independent(centres, copies, seed):
    rng = np.random.default_rng(seed)
    c = np.asarray(centres)
    d = np.abs(c[:, None, :] - c[None, :, :]).max(-1) + np.eye(len(c)) * 1e9
    m = np.abs(c[:, None, :] + c[None, :, :]).max(-1)  # mirror images merge too
    assume(d.min() > 1e-2 and m.min() > 1e-2)  # distinct gaits stay distinct
    pts = np.repeat(c, copies, axis=0) * (1 + 1e-9 * rng.standard_normal((len(c) * copies, 2)))
    reps, labels, counts = deduplicate(pts)
    assert counts.sum() == len(pts) and len(reps) == len(c)
    again, _, counts2 = deduplicate(reps)
    assert len(again) == len(reps) and np.all(counts2 == 1)  # idempotent
    perm = rng.permutation(len(pts))
    reps_p, _, counts_p = deduplicate(pts[perm])
    key = lambda r, n: sorted(  # noqa: E731  (a set of (|rates| rounded, count))
        (tuple(np.round(np.abs(x), 6)), int(k)) for x, k in zip(r, n, strict=True)
    )
    assert key(reps_p, counts_p) == key(reps, counts)
