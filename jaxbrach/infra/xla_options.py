"""The XLA options every jaxbrach program is compiled with, chosen by measurement.

- `xla_cpu_use_fusion_emitters=False`: XLA:CPU's newer MLIR fusion emitters take ~1.5x longer
  to compile our programs (Newton over diffrax solves with events) for no faster runs.
  Measured on the 2-core CI machine: the two-link search chunk program 2.0 s vs 3.3-3.7 s of
  XLA compile, runs within noise (1.4-1.8 ms/guess either way); the five-link 3.0 vs 4.1 s.
  It is a CPU-only option; other backends ignore it.

The lowest module of the chain `jit` -> `stored` -> `exported` -> `disk`, `xla_options`
(each imports only those after it): `jit` compiles with these options, `stored` and
`exported` compile the programs they keep with them and `exported` hashes them into its keys.
"""

XLA_OPTIONS = {"xla_cpu_use_fusion_emitters": False}
