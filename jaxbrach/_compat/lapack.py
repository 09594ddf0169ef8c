"""LAPACK's function pointers for programs that are only loaded (jax-ml/jax#28908).

An executable deserialised by `jax.experimental.serialize_executable.deserialize_and_load`
calls LAPACK (XLA:CPU's `lax.linalg`: LU, Cholesky, triangular solves) through function
pointers that jaxlib 0.10 fills in only when some program with a linear-algebra op is
*lowered* in the process.  A process that only loads stored programs (`infra.stored`: the
warm start) segfaults at its first `lax.linalg` call (tests/test_warm_start.py reproduces
it, and fails once jax fixes it: then remove this).  `jax.export` does the same
initialisation before its calls; `infra.disk.deserialize` calls `initialize()` before each
load, on CPU only.  The function is jax's own, `jax._src.lax.linalg.initialize_lapack`, not
re-exported by jax 0.10 (idempotent; under a lock: one initialisation at a time).
"""

from __future__ import annotations

import threading

_LOCK = threading.Lock()


def initialize() -> None:
    """jax's LAPACK initialisation (see the module docstring)."""
    from jax._src.lax import linalg  # initialize_lapack: not re-exported by jax 0.10

    with _LOCK:
        linalg.initialize_lapack()
