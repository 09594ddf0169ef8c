"""Let optimistix and lineax trace inside `jax.shard_map` (equinox 0.13.8, lineax 0.1.1).

Inside `shard_map`, a traced array's abstract value carries the manual mesh in its
`sharding`, but `jax.eval_shape` of the same value inside that trace does not.  equinox's
closure conversion (behind every optimistix root find, diffrax's event location among them)
and lineax's structure checks compare `ShapeDtypeStruct`s *with* their sharding, so a root
find inside `shard_map` fails although shapes and dtypes agree:

    ValueError: Closure-converted function called with different dynamic arguments ...
    Called with: ((f64[],), {})   Closure-converted with: ((f64[],), {})

(and then "pytree does not match out_structure" in lineax; equinox PR #1261).  Both checks
guard against calling a function with arguments of another *structure*; the sharding of a
value never changes its structure.  `sharding_blind_structure_checks()` makes them compare
shapes and dtypes only, while a program is traced and lowered, and puts the library
functions back afterwards.

The patched functions (equinox's `_strip_weak_dtype`, lineax's `strip_weak_dtype`) turn
values into `ShapeDtypeStruct`s that drop the weak type, as before, and now the sharding as
well.  Besides the checks, lineax uses them for its operators' input and output structures
(to ravel, to build identities); those need shapes and dtypes only, so no number changes
(tested: the sharded search gives the one-device codes and roots).  If a later equinox or
lineax fixes this, the patch is harmless: it only drops what a fix would ignore.  If they
rename the functions, nothing is patched, and a sharded search that fails says so.
"""

from __future__ import annotations

import contextlib
import sys
import threading

import jax

_LOCK = threading.RLock()  # re-entrant: a nested block is a no-op in effect
_TARGETS = (("equinox._ad", "_strip_weak_dtype"), ("lineax._misc", "strip_weak_dtype"))


def _strip_weak_dtype_and_sharding(tree):
    return jax.tree.map(
        lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype) if type(x) is jax.ShapeDtypeStruct else x,
        tree,
    )


@contextlib.contextmanager
def sharding_blind_structure_checks():
    """Within this block, equinox's and lineax's structure checks ignore sharding.

    Every module of those packages that imported one of the functions by name is patched
    too.  Holds a lock, so concurrent blocks (threads) do not undo each other's patch;
    other threads that trace meanwhile see the looser checks too (no numbers change)."""
    with _LOCK:
        saved = []
        for module_name, attr in _TARGETS:
            module = sys.modules.get(module_name)
            original = getattr(module, attr, None)
            if original is None:
                continue  # a version without it: nothing to patch
            package = module_name.split(".")[0] + "."
            for name, mod in list(sys.modules.items()):
                if (name + ".").startswith(package) and getattr(mod, attr, None) is original:
                    saved.append((mod, attr, original))
                    setattr(mod, attr, _strip_weak_dtype_and_sharding)
        try:
            yield
        finally:
            for mod, attr, original in saved:
                setattr(mod, attr, original)
