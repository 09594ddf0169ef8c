"""`ScopedPatch`: library functions replaced by jaxbrach's wrappers only while jaxbrach traces.

A block `with patch():` puts the wrappers in place when the first block (of any thread)
starts and the library's own functions back when the last one ends: a lock and a count of
the blocks under way, so that concurrent blocks (jaxbrach traces on worker threads too) do
not undo each other.  Which functions, and their wrappers, are looked up once, under the
lock, the first time a block starts (a thread that looked while another thread's wrappers
were in place would take the wrappers for the library's own: the wrappers are marked, and
a lookup that finds a mark finds nothing).  Where the lookup finds nothing (the library
changed), blocks change nothing.

While the wrappers are in place, other threads that call the library meanwhile get them
too: each wrapper must give them what the library's own function would (the wrappers of
`clip_floor` give the same numbers; those of `error_mode` pass the call through unchanged
for a thread that is not tracing for jaxbrach).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from typing import Any

MARK = "_jaxbrach_wrapper"  # set on every wrapper (`marked`): never taken for the library's

# (module, attribute, the library's function, its wrapper)
Patches = list[tuple[Any, str, Any, Any]]


def marked(wrapper):
    """`wrapper`, marked as one of jaxbrach's (`is_marked`)."""
    setattr(wrapper, MARK, True)
    return wrapper


def is_marked(obj) -> bool:
    return getattr(obj, MARK, False)


class ScopedPatch:
    """The wrappers that `find()` returns, in place while any `with self():` block runs.

    `find()` returns the patches (module, attribute, original, wrapper), or None where the
    library is not the one the wrappers were written for (then nothing is patched; it is
    called once, under the lock)."""

    def __init__(self, find: Callable[[], Patches | None]):
        self._find = find
        self._lock = threading.RLock()
        self._found: list[Patches | None] = []  # [find()'s answer], once
        self._active = 0  # blocks under way (any thread) while the wrappers are in place

    def patches(self) -> Patches | None:
        """`find()`'s answer, looked up once."""
        if self._found:  # (set once, under the lock: read without it)
            return self._found[0]
        with self._lock:
            if not self._found:
                self._found.append(self._find())
            return self._found[0]

    @property
    def active(self) -> bool:
        """Whether the wrappers are in place now."""
        return self._active > 0

    def acquire(self) -> None:
        """Start a block: the wrappers in place (if this is the first block under way)."""
        patches = self.patches()
        if not patches:
            return
        with self._lock:
            if self._active == 0:
                for module, attr, _, wrapper in patches:
                    setattr(module, attr, wrapper)
            self._active += 1

    def release(self) -> None:
        """End a block started by `acquire`: the library's own functions back (if this was
        the last block under way)."""
        patches = self.patches()
        if not patches:
            return
        with self._lock:
            self._active -= 1
            if self._active == 0:
                for module, attr, original, _ in patches:
                    setattr(module, attr, original)

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        self.acquire()
        try:
            yield
        finally:
            self.release()
