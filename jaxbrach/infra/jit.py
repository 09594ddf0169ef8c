"""The one `jit` every jaxbrach program is compiled with.

`eqx.filter_jit` plus XLA options chosen by measurement:

- `xla_cpu_use_fusion_emitters=False`: XLA:CPU's newer MLIR fusion emitters take ~1.5x longer
  to compile our programs (Newton over diffrax solves with events) for no faster runs.
  Measured on the 2-core CI machine: the two-link search chunk program 2.0 s vs 3.3-3.7 s of
  XLA compile, runs within noise (1.4-1.8 ms/guess either way); the five-link 3.0 vs 4.1 s.
  It is a CPU-only option; other backends ignore it.
"""

from __future__ import annotations

import equinox as eqx

XLA_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

jit = eqx.filter_jit(compiler_options=XLA_OPTIONS)
