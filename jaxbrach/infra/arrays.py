"""Host-side arrays: NumPy where a value is concrete, jax where it is traced.

An eager jax operation on concrete values (`jnp.asarray`, `jnp.stack`, an index, a sum) is
a small program of its own, traced, lowered and compiled or looked up in the compilation
cache: 5-45 ms each on the CPU.  A warm `jaxbrach solve` ran 29 of them on its main thread
(0.35 s, of a 2.5 s process) building its model, its unknowns and the stored programs'
arguments.  The code that builds those uses these instead, so that it costs nothing where
it runs on the host and still traces where it runs inside a transformation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def traced(*xs) -> bool:
    """Whether any leaf of `xs` is a tracer (inside jit, vmap, grad, ...)."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(xs))


def host_array(x, dtype=float):
    """`x` as a NumPy array of `dtype` (float: float64), or as a jax array where traced."""
    return jnp.asarray(x, dtype) if traced(x) else np.asarray(x, dtype)


def host_stack(xs, dtype=float):
    """`xs` stacked as one NumPy array of `dtype`, or with jax where any is traced."""
    if not xs:
        return np.zeros((0,), dtype)
    if traced(*xs):
        return jnp.stack([jnp.asarray(x, dtype) for x in xs])
    return np.stack([np.asarray(x, dtype) for x in xs])
