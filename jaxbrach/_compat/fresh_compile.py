"""Compiles that the persistent compilation cache did not answer (jaxlib 0.10.2).

jaxlib 0.10.2's XLA:CPU serialises an executable that *came from* the persistent
compilation cache without its kernels: `serialize_executable.serialize` of it succeeds, but
the stored program fails where it is loaded and run ("Function ... not found";
tests/test_warm_start.py reproduces it; no upstream report found: docs/compat.md has one to
file).  `infra.stored` serialises the executables it keeps, so it compiles them with
`fresh_compile`: the compile options carry a salt (a timeout of CPU collectives, which
jaxbrach's programs have none of: the code is the same, bit for bit) that gives the program
its own cache key, and a compile the cache still answers (jax.monitoring's cache-hit event,
counted per thread) is redone with another salt.  The listener is registered at the first
`fresh_compile` and only counts.
"""

from __future__ import annotations

import random
import threading

import jax

_CACHE_HIT = "/jax/compilation_cache/cache_hits"  # jax.monitoring's event for a cache hit
SALT = "xla_cpu_collective_call_warn_stuck_seconds"  # a CPU collectives' timeout: no code
_HITS = threading.local()  # cache hits seen by this thread's compiles
_LISTENING: list[bool] = []
_LOCK = threading.Lock()


def _count_hit(event: str, **_) -> None:
    if event == _CACHE_HIT:
        _HITS.n = getattr(_HITS, "n", 0) + 1


def _listen() -> None:
    with _LOCK:
        if not _LISTENING:
            jax.monitoring.register_event_listener(_count_hit)
            _LISTENING.append(True)


def fresh_compile(lowered, key: str, options: dict):
    """`lowered.compile(options)`, compiled by XLA, not loaded from the compilation cache:
    salted with the first 6 hex digits of `key`, then with a random salt."""
    _listen()
    for salt in (int(key[:6], 16), random.randrange(1 << 24)):
        before = getattr(_HITS, "n", 0)
        compiled = lowered.compile({**options, SALT: 10**8 + salt})
        if getattr(_HITS, "n", 0) == before:
            return compiled
    raise RuntimeError("the compilation cache answered a salted compile twice")
