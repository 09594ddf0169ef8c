"""The two private jax names that `infra.jit` needs (jax 0.10 re-exports neither).

* `trace_state_clean()` (`jax._src.core`): whether no transformation is tracing, so that a
  jaxbrach function called at top level can be compiled with its own XLA options (JAX takes
  compiler options on a top-level `jax.jit` only).
* `LinearizeTracer` (`jax._src.interpreters.ad`): the tracers of `jax.grad`, `jax.vjp` and
  `jax.linearize` (jax 0.10's direct linearize), so that `solver.solve` can tell reverse mode
  from forward mode.  None where this jax has no such class (then nothing is reverse mode).
"""

from __future__ import annotations

from jax._src import core as _core
from jax._src.interpreters import ad as _ad

LinearizeTracer = getattr(_ad, "LinearizeTracer", None)


def trace_state_clean() -> bool:
    """Whether no JAX transformation (jit, vmap, jvp, grad, ...) is tracing right now."""
    return _core.trace_state_clean()
