"""Workarounds for jax, jaxlib, equinox, lineax and diffrax: every library internal that
jaxbrach touches (a private name, a wrapped function) is here, and nowhere else in
jaxbrach's rooms but `distributed` (jax's cluster detection and distributed client).

* `error_mode`: equinox's runtime checks in NaN mode in the programs jaxbrach traces, and
  only there (`own_error_mode`);
* `clip_floor`: `diffeqsolve`, diffrax's without its 100 unrolled `prevbefore` calls;
* `structure_checks`: equinox's and lineax's structure checks inside `shard_map`
  (equinox PR #1261);
* `lapack`: LAPACK's function pointers for programs that are only loaded (jax-ml/jax#28908);
* `fresh_compile`: compiles that the persistent cache did not answer, for executables that
  are serialised (jaxlib 0.10.2 serialises cache-loaded ones without their kernels);
* `jax_private`: `trace_state_clean` and `LinearizeTracer`, which jax 0.10 does not export;
* `scoped`: `ScopedPatch`, the machinery that puts wrappers in place only while jaxbrach
  traces (a lock and a count of the blocks under way, across threads).

docs/compat.md has the supported versions and, for each workaround, what it wraps, where it
is scoped, the test that proves the scope and the upstream issue.  This `__init__` imports
nothing; the modules import jax (and numpy) at most, and equinox, lineax or diffrax only
when a workaround is first used (`jaxbrach solve` from stored programs imports no diffrax).
"""
