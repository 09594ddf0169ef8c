"""`diffeqsolve`: `diffrax.diffeqsolve` without diffrax's 100 unrolled `prevbefore` calls.

diffrax 0.7.1 (PR #660, https://github.com/patrick-kidger/diffrax/pull/660) rounds a step
onto t1 when it ends within 100 ULPs of t1.  Its integration loop (`diffrax._integrate.loop`,
0.7.2) computes that threshold by calling `equinox.internal.prevbefore` 100 times in a row
in Python, and each call is ~17 XLA operations (bitcasts, compares, selects): ~1,700
operations in every compiled `diffeqsolve`, a sixth of the verification's stride-map program
and a third of the Newton solve's.  They cost little at run time (once per solve) but every
process that loads a stored program parses and analyses each of them again (the warm start,
`infra.stored`), and every cold compile optimises them.

`diffeqsolve` here calls diffrax's own with two of its functions wrapped while it traces:
`loop` computes the same threshold once, `hundred_ulps_below(t1)` (a few operations: the
bit pattern moved by 100; diffrax's own 100 calls, in a `fori_loop`, where that shortcut
would not be exact), and `_clip_to_end`, diffrax's use of the threshold, gets that value
instead of diffrax's.  diffrax's 100 calls are still traced, but nothing uses their result,
so XLA drops them.  The threshold is bit-for-bit diffrax's for float64 and float32 (tested), so
no result changes.  No upstream issue asks for this (docs/compat.md has a report to file);
if a later diffrax changes `loop` or `_clip_to_end` (their source no longer has the lines
below), nothing is wrapped and the programs are simply larger.

The wrappers are in place only while some thread runs jaxbrach's `diffeqsolve` (the shared
machinery of `scoped.ScopedPatch`); a thread that traces diffrax meanwhile gets them too, and
the same numbers.  `diffeqsolve` also traces with jaxbrach's error mode (`error_mode`).
"""

from __future__ import annotations

import functools
import inspect
import threading

import jax
import jax.numpy as jnp
from jax import lax

from .error_mode import own_error_mode
from .scoped import ScopedPatch, is_marked, marked

ULPS = 100  # diffrax's margin (PR #660)
# the lines of diffrax 0.7.2 that this module relies on, as they stand in its source
_LOOP_LINES = (
    "t1_clip_floor = t1",
    f"for _ in range({ULPS}):",
    "t1_clip_floor = eqxi.prevbefore(t1_clip_floor)",
    "tnext = _clip_to_end(tprev, tnext, t1, t1_clip_floor, keep_step)",
)
_CLIP_LINES = ("def _clip_to_end(tprev, tnext, t1, t1_clip_floor, keep_step):",)
_LOCAL = threading.local()  # .floors: (t1, its threshold) of the loops this thread traces


def _chain(x):
    """diffrax's own threshold: `prevbefore` 100 times (in a loop: one copy of it)."""
    import equinox.internal as eqxi

    return lax.fori_loop(0, ULPS, lambda _, v: eqxi.prevbefore(v), x)


@jax.custom_jvp
def hundred_ulps_below(x):
    """`equinox.internal.prevbefore` applied 100 times to `x`, bit for bit.

    For 2 * tiny <= |x| (tiny: the smallest normal number) and x > -max / 2, the 100
    numbers below x are all normal and nonzero, and IEEE bit patterns of one sign are
    ordered like their values: the answer is x's bit pattern moved by 100 towards -inf.
    Otherwise (0, denormals, -inf, NaN, and anything a backend's flushing of denormals
    could make differ) it runs diffrax's 100 calls.  float32 alike; other dtypes: the 100
    calls.  A scalar takes one branch (`lax.cond`); an array computes both (`where`)."""
    x = jnp.asarray(x)
    ints = {8: jnp.int64, 4: jnp.int32}.get(x.dtype.itemsize)
    if ints is None or not jnp.issubdtype(x.dtype, jnp.floating):  # (float16 etc.)
        return _chain(x)
    finfo = jnp.finfo(x.dtype)
    bits = lax.bitcast_convert_type(x, ints)
    moved = lax.bitcast_convert_type(bits + jnp.where(x > 0, -ULPS, ULPS).astype(ints), x.dtype)
    # (-max / 2: far from -inf, past which the bit pattern would run into NaNs)
    plain = (jnp.abs(x) >= 2 * finfo.tiny) & (x > -finfo.max / 2)  # (False for NaN)
    if x.ndim:
        return jnp.where(plain, moved, _chain(x))
    return lax.cond(plain, lambda: moved, lambda: _chain(x))


@hundred_ulps_below.defjvp
def _hundred_ulps_below_jvp(primals, tangents):  # like prevbefore's: the tangent passes
    return hundred_ulps_below(primals[0]), tangents[0]


def _floors() -> list:
    if not hasattr(_LOCAL, "floors"):
        _LOCAL.floors = []
    return _LOCAL.floors


def _wrap_loop(original):
    @marked
    @functools.wraps(original)
    def loop(*args, **kwargs):
        if "t1" not in kwargs:  # (diffrax 0.7.2 passes it by name)
            return original(*args, **kwargs)
        floors = _floors()
        floors.append((kwargs["t1"], hundred_ulps_below(kwargs["t1"])))
        try:
            return original(*args, **kwargs)
        finally:
            floors.pop()

    return loop


def _wrap_clip(original):
    @marked
    @functools.wraps(original)
    def clip_to_end(tprev, tnext, t1, t1_clip_floor, keep_step):
        floors = _floors()
        if floors and floors[-1][0] is t1:  # the loop being traced: its threshold
            t1_clip_floor = floors[-1][1]
        return original(tprev, tnext, t1, t1_clip_floor, keep_step)

    return clip_to_end


def source_matches(loop_source: str, clip_source: str) -> bool:
    """Whether diffrax's `loop` and `_clip_to_end` have the lines this module relies on."""
    return all(line in loop_source for line in _LOOP_LINES) and all(
        line in clip_source for line in _CLIP_LINES
    )


def _find_originals():
    """diffrax's `loop` and `_clip_to_end`, or None where their source is not the one this
    module was written for, or where they are jaxbrach's wrappers (in place: a thread
    looking while another's block runs)."""
    import diffrax._integrate as _integrate

    loop, clip = getattr(_integrate, "loop", None), getattr(_integrate, "_clip_to_end", None)
    if loop is None or clip is None or is_marked(loop) or is_marked(clip):
        return None
    try:
        sources = inspect.getsource(loop), inspect.getsource(clip)
    except (OSError, TypeError):  # no source files (a frozen install): leave them alone
        return None
    return (loop, clip) if source_matches(*sources) else None


def _find_patches():
    originals = _find_originals()
    if originals is None:
        return None
    import diffrax._integrate as _integrate

    loop, clip = originals
    return [
        (_integrate, "loop", loop, _wrap_loop(loop)),
        (_integrate, "_clip_to_end", clip, _wrap_clip(clip)),
    ]


_PATCH = ScopedPatch(_find_patches)  # looked up once, under its lock


def compact_threshold():
    """Within this block diffrax's loops compute their threshold once (see the module
    docstring); other threads tracing diffrax meanwhile get it too (the same numbers).
    diffrax's own functions are put back when the last block (of any thread) ends."""
    return _PATCH()


def diffeqsolve(*args, **kwargs):
    """`diffrax.diffeqsolve(*args, **kwargs)`, with `compact_threshold` and jaxbrach's error
    mode (`error_mode.own_error_mode`) while it traces."""
    import diffrax

    with compact_threshold(), own_error_mode():
        return diffrax.diffeqsolve(*args, **kwargs)
