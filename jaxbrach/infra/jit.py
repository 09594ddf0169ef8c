"""The one `jit` every jaxbrach program is compiled with.

`eqx.filter_jit` plus the XLA options chosen by measurement (`xla_options.XLA_OPTIONS`).
JAX accepts compiler options on a top-level `jax.jit` only ("compiler_options can only be
passed to top-level jax.jit"), so a jaxbrach function called inside the user's own
`jax.jit`, `jax.vmap` or `jax.jacfwd` runs as a plain `eqx.filter_jit` (inlined into the
user's program, which is compiled with the user's options).

Every call and `.lower` of a `jit` function traces inside `own_error_mode()`
(`jaxbrach._compat.error_mode`): the checks of jaxbrach's programs are NaN checks (failures
are result codes), and nobody else's are.

The top of the chain `jit` -> `stored` -> `exported` -> `disk`, `xla_options`: each
module imports only modules after it.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax

from .._compat.error_mode import own_error_mode
from .._compat.jax_private import LinearizeTracer, trace_state_clean
from .stored import call_stored
from .xla_options import XLA_OPTIONS as XLA_OPTIONS  # (re-exported: its old home)


def top_level() -> bool:
    """Whether no JAX transformation (jit, vmap, jvp, grad, ...) is tracing right now."""
    return trace_state_clean()


def reverse_mode_traced(*xs) -> bool:
    """Whether any leaf of xs is traced by `jax.grad`/`jax.vjp`/`jax.linearize` (jax 0.10's
    direct linearize: their tracers are `LinearizeTracer`s; `jax.jacfwd`/`jax.jvp` give
    `JVPTracer`s).  False where this jax has no such class."""
    if LinearizeTracer is None:
        return False
    return any(isinstance(leaf, LinearizeTracer) for leaf in jax.tree.leaves(xs))


class _Jitted:
    """A function compiled with `XLA_OPTIONS` when called at top level, and as a plain
    `eqx.filter_jit` inside another transformation.  `.lower` and `__wrapped__` are
    `eqx.filter_jit`'s (the search lowers its chunk program ahead of time)."""

    def __init__(self, fun, store: str | None = None):
        functools.update_wrapper(self, fun)
        self._options = eqx.filter_jit(fun, compiler_options=XLA_OPTIONS)
        self._plain = eqx.filter_jit(fun)
        self._store = store

    def __call__(self, *args, **kwargs):
        with own_error_mode():  # (for the traces; ~10 us where none is needed)
            if not top_level():
                return self._plain(*args, **kwargs)
            if self._store is not None:
                return call_stored(self._store, self, args, kwargs)
            return self._options(*args, **kwargs)

    def lower(self, *args, **kwargs):
        with own_error_mode():
            return self._options.lower(*args, **kwargs)

    def __getattr__(self, name):  # the rest of eqx.filter_jit's wrapper (e.g. `_cached`)
        if name in ("_options", "_plain", "_store"):  # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self._options, name)


def jit(fun=None, *, store: str | None = None):
    """`@jit`, `jit(fun)` or `@jit(store="name")`: see the module docstring; with `store`, a
    top-level call runs the program stored on disk under that name (`infra/stored.py`)."""
    if fun is None:
        return functools.partial(_Jitted, store=store)
    return _Jitted(fun, store)
