"""`_compat.clip_floor`: diffrax's 100-ULP threshold computed once, bit for bit, and only
while jaxbrach's own `diffeqsolve` traces."""

import threading

import diffrax
import diffrax._integrate as integrate
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxbrach._compat import clip_floor


def _hundred_calls(x):
    for _ in range(100):
        x = eqxi.prevbefore(x)
    return x


def _same_bits(a, b):
    """Elementwise: the same bit pattern, or both NaN (any payload)."""
    a, b = np.atleast_1d(np.asarray(a)), np.atleast_1d(np.asarray(b))
    ints = np.int64 if a.dtype == np.float64 else np.int32
    return (a.view(ints) == b.view(ints)) | (np.isnan(a) & np.isnan(b))


def _values(dtype):
    """Edge cases (zeros, denormals, the smallest normals, infinities, NaN, the largest
    numbers, powers of two and their neighbours) and random bit patterns."""
    fi = np.finfo(dtype)
    ints = np.int64 if dtype == np.float64 else np.int32
    pw = np.ldexp(np.ones(1, dtype), np.arange(fi.minexp, fi.maxexp)).astype(dtype)
    near = np.concatenate([pw, -pw, np.nextafter(pw, 0), np.nextafter(pw, np.inf)])
    special = np.array(
        [0, -0.0, fi.tiny, -fi.tiny, 2 * fi.tiny, -2 * fi.tiny, fi.smallest_subnormal,
         -fi.smallest_subnormal, 3 * fi.smallest_subnormal, np.inf, -np.inf, np.nan,
         fi.max, -fi.max, -fi.max / 2, np.nextafter(-fi.max / 2, 0), fi.max / 2, 1, 0.5, -1,
         0.4, 2.0, 1e-30, -1e-30],
        dtype=dtype,
    )  # fmt: skip
    if dtype == np.float64:
        nans = np.array([2**64 - 1, 2**63 - 1, 0x7FF8000000000001], np.uint64)
    else:
        nans = np.array([2**32 - 1, 2**31 - 1, 0x7FC00001], np.uint32)
    special = np.concatenate([special, nans.view(dtype)])  # NaNs whose payload would wrap
    rng = np.random.default_rng(0)
    bits = rng.integers(np.iinfo(ints).min, np.iinfo(ints).max, 50_000, dtype=ints)
    uniform = rng.uniform(-5, 5, 500).astype(dtype)
    return np.concatenate([special, near, bits.view(dtype), uniform])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_threshold_is_diffraxs_bit_for_bit(dtype):
    """`hundred_ulps_below` equals diffrax's 100 `prevbefore` calls on every value tried
    (NaN: a NaN), one by one and under vmap (where both branches run)."""
    xs = _values(dtype)
    ours = np.asarray(jax.jit(jax.vmap(clip_floor.hundred_ulps_below))(xs))
    theirs = np.asarray(jax.jit(jax.vmap(_hundred_calls))(xs))
    assert ours.dtype == theirs.dtype == dtype
    same = _same_bits(ours, theirs)
    assert same.all(), xs[~same][:5]
    one, calls = jax.jit(clip_floor.hundred_ulps_below), jax.jit(_hundred_calls)
    for x in xs[:27]:  # the edge cases, unbatched (the cond takes one branch)
        assert _same_bits(one(x), calls(x)).all(), x


def test_threshold_of_an_array():
    """Unbatched arrays (no cond: both branches, selected) give the same bits."""
    xs = _values(np.float64)[:27]
    ours, theirs = jax.jit(clip_floor.hundred_ulps_below)(xs), jax.jit(_hundred_calls)(xs)
    assert _same_bits(ours, theirs).all()


def test_threshold_passes_the_tangent():
    """Like diffrax's `prevbefore`: the derivative of the threshold in t1 is 1."""
    _, tangent = jax.jvp(clip_floor.hundred_ulps_below, (0.7,), (3.0,))
    assert float(tangent) == 3.0


def _solve(solve, y0, t1):
    return solve(
        diffrax.ODETerm(lambda t, y, args: jnp.stack([y[1], -jnp.sin(y[0])])),
        diffrax.Dopri8(),
        t0=0.0,
        t1=t1,
        dt0=None,
        y0=y0,
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-12),
        saveat=diffrax.SaveAt(ts=jnp.linspace(0.0, t1, 5)),
    ).ys


def test_same_solution_and_a_smaller_program():
    """The same numbers as `diffrax.diffeqsolve`; the compiled program has lost diffrax's
    unrolled `prevbefore` calls (~17 operations each, 2 bitcasts among them)."""
    y0, t1 = jnp.array([1.2, 0.1]), jnp.asarray(2.5)
    ours, theirs = (
        jax.jit(lambda y, t: _solve(clip_floor.diffeqsolve, y, t)),
        jax.jit(lambda y, t: _solve(diffrax.diffeqsolve, y, t)),
    )
    np.testing.assert_array_equal(np.asarray(ours(y0, t1)), np.asarray(theirs(y0, t1)))
    text = {
        "ours": ours.lower(y0, t1).compile().as_text(),
        "theirs": theirs.lower(y0, t1).compile().as_text(),
    }
    casts = {k: v.count("bitcast-convert(") for k, v in text.items()}
    lines = {k: v.count("\n") for k, v in text.items()}
    assert casts["theirs"] >= 200 > 20 >= casts["ours"], casts
    assert lines["ours"] < lines["theirs"] - 1000, lines


def test_wrappers_only_while_jaxbrach_traces():
    """diffrax's own `loop` and `_clip_to_end` are in place outside `clip_floor.diffeqsolve`,
    the wrappers inside it (seen from the vector field, which runs as diffrax traces), and
    diffrax's own again once every thread's call has ended."""
    originals = (integrate.loop, integrate._clip_to_end)
    seen = []

    def run(solve):
        def field(t, y, args):  # a new one each time: no trace is reused from a cache
            seen.append((integrate.loop, integrate._clip_to_end))
            return -y

        return solve(
            diffrax.ODETerm(field), diffrax.Tsit5(), t0=0.0, t1=1.0, dt0=0.1, y0=jnp.ones(2)
        ).ys

    jax.jit(lambda: run(diffrax.diffeqsolve))()  # a plain diffrax call: nothing wrapped
    assert all(s == originals for s in seen)
    seen.clear()
    threads = [threading.Thread(target=lambda: jax.jit(lambda: run(clip_floor.diffeqsolve))())]
    threads += [threading.Thread(target=lambda: jax.jit(lambda: run(clip_floor.diffeqsolve))())]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert seen and all(s[0] is not originals[0] and s[1] is not originals[1] for s in seen)
    assert all(s[0].__wrapped__ is originals[0] for s in seen)  # wrapped, not replaced
    assert (integrate.loop, integrate._clip_to_end) == originals


def test_other_diffrax_sources_are_left_alone():
    """Where diffrax's loop no longer has the lines the wrappers rely on (another version),
    nothing is wrapped."""
    import inspect

    loop_src = inspect.getsource(integrate.loop)
    clip_src = inspect.getsource(integrate._clip_to_end)
    assert clip_floor.source_matches(loop_src, clip_src)  # diffrax 0.7.2, installed
    assert not clip_floor.source_matches(loop_src.replace("range(100)", "range(50)"), clip_src)
    assert not clip_floor.source_matches(loop_src, clip_src.replace("t1_clip_floor", "floor"))


def test_wrappers_are_never_taken_for_diffraxs_own():
    """While the wrappers are in place, looking diffrax's functions up finds none (a thread
    that looked then would otherwise wrap the wrappers and never put diffrax's back)."""
    with clip_floor.compact_threshold():
        assert clip_floor._find_originals() is None
    assert clip_floor._find_originals() == (integrate.loop, integrate._clip_to_end)
