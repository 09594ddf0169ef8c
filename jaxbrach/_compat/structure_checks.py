"""Let optimistix and lineax trace inside `jax.shard_map` (equinox 0.13.8, lineax 0.1.1).

Inside `shard_map`, a traced array's abstract value carries the manual mesh in its
`sharding`, but `jax.eval_shape` of the same value inside that trace does not.  equinox's
closure conversion (behind every optimistix root find, diffrax's event location among them)
and lineax's structure checks compare `ShapeDtypeStruct`s *with* their sharding, so a root
find inside `shard_map` fails although shapes and dtypes agree:

    ValueError: Closure-converted function called with different dynamic arguments ...
    Called with: ((f64[],), {})   Closure-converted with: ((f64[],), {})

(and then "pytree does not match out_structure" in lineax; equinox PR #1261,
https://github.com/patrick-kidger/equinox/pull/1261).  Both checks guard against calling a
function with arguments of another *structure*; the sharding of a value never changes its
structure.  `sharding_blind_structure_checks()` makes them compare shapes and dtypes only,
while a program is traced and lowered, and puts the library functions back afterwards.

It *wraps* the two functions the checks go through (equinox's `_strip_weak_dtype`, lineax's
`strip_weak_dtype`): the wrapper calls the library's own function and then drops only the
sharding of the `ShapeDtypeStruct`s it returns; shape, dtype, weak type and everything else
stay as the library made them.  Besides the checks, lineax uses the function for its
operators' input and output structures (to ravel, to build identities); those need shapes
and dtypes only, so no number changes (tested: the sharded search gives the one-device codes
and roots).  If a later equinox or lineax fixes this, the wrapper is harmless: it only drops
what a fix would ignore.  If they rename or remove a function, or it no longer returns
`ShapeDtypeStruct`s, that function is left alone and a `RuntimeWarning` names it and the
installed versions (a sharded search may then fail with the error above).

Unlike `scoped.ScopedPatch` (the other wrappers of this package), a block looks the two
functions up each time it starts (every module of the package that imported one by name
gets the wrapper, and a changed library is warned about at each block) and holds its lock
until it ends (sharded programs are traced one at a time; other threads tracing meanwhile
get the looser checks, which change no number).  Used by `searcher.batch` around tracing
and lowering the sharded search program only.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.metadata
import sys
import threading
import warnings

import jax
import numpy as np

from .scoped import is_marked, marked

_LOCK = threading.RLock()  # re-entrant: a nested block (same thread) patches nothing more
# (module, function): the functions behind equinox's and lineax's structure checks
_TARGETS = (("equinox._ad", "_strip_weak_dtype"), ("lineax._misc", "strip_weak_dtype"))
_VERSIONED = ("jax", "equinox", "lineax")  # named in the warnings


def _versions() -> str:
    out = []
    for pkg in _VERSIONED:
        try:
            out.append(f"{pkg} {importlib.metadata.version(pkg)}")
        except importlib.metadata.PackageNotFoundError:
            out.append(f"{pkg} (not installed)")
    return ", ".join(out)


def _warn(target: str, reason: str) -> None:
    warnings.warn(
        f"jaxbrach._compat.structure_checks: {target} {reason} ({_versions()}; written for "
        "equinox 0.13.8, lineax 0.1.1), so it is left alone: inside shard_map its structure "
        "checks still compare shardings, and a root find may fail with 'Closure-converted "
        "function called with different dynamic arguments' (equinox PR #1261).",
        RuntimeWarning,
        stacklevel=4,
    )


def _drop_sharding(x):
    if isinstance(x, jax.ShapeDtypeStruct):
        return x.update(sharding=None)  # keeps shape, dtype, weak_type, manual_axis_type, ...
    return x


def _sharding_blind(original):
    """`original`, then the sharding of every `ShapeDtypeStruct` it returns dropped."""

    @functools.wraps(original)  # sets __wrapped__ = original
    def strip(tree):
        return jax.tree.map(_drop_sharding, original(tree))

    return marked(strip)  # never wrapped again (a nested block)


@functools.cache
def _unwrappable(original) -> str | None:
    """Why `original` cannot be wrapped (it does not return `ShapeDtypeStruct`s any more),
    or None.  Probed once per function, on a struct with a sharding."""
    sharding = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    probe = jax.ShapeDtypeStruct((2,), np.float32, sharding=sharding, weak_type=True)
    try:
        out = original([probe])
    except Exception as e:  # noqa: BLE001  (any failure means: a changed library)
        return f"raises {type(e).__name__}: {e} on a list of one ShapeDtypeStruct"
    leaves = jax.tree.leaves(out)
    if len(leaves) != 1 or not isinstance(leaves[0], jax.ShapeDtypeStruct):
        return f"no longer returns ShapeDtypeStructs (a list of one gave {out!r})"
    return None


@contextlib.contextmanager
def sharding_blind_structure_checks():
    """Within this block, equinox's and lineax's structure checks ignore sharding.

    Every module of those packages that imported one of the functions by name gets the
    wrapper too.  Holds a lock, so concurrent blocks (threads) do not undo each other's
    patch; other threads that trace meanwhile see the looser checks too (no numbers
    change).  On exit the library's own functions are put back."""
    with _LOCK:
        saved = []
        for module_name, attr in _TARGETS:
            target = f"{module_name}.{attr}"
            try:
                module = importlib.import_module(module_name)
            except ImportError as e:
                _warn(target, f"cannot be imported ({e})")
                continue
            original = getattr(module, attr, None)
            if original is None:
                _warn(target, "does not exist")
                continue
            if is_marked(original):
                continue  # an enclosing block of this thread has patched it already
            reason = _unwrappable(original)
            if reason is not None:
                _warn(target, reason)
                continue
            wrapper = _sharding_blind(original)
            package = module_name.split(".")[0] + "."
            for name, mod in list(sys.modules.items()):
                if (name + ".").startswith(package) and getattr(mod, attr, None) is original:
                    saved.append((mod, attr, original))
                    setattr(mod, attr, wrapper)
        try:
            yield
        finally:
            for mod, attr, original in reversed(saved):
                setattr(mod, attr, original)
