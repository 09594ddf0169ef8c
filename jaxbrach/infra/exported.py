"""Traced programs kept on disk beside JAX's compilation cache (`jax.export`).

JAX's persistent compilation cache skips XLA's compile on a later run, but every new
process still traces and lowers the program first: 1.4-2 s for the search's chunk program
(a Newton over diffrax solves, differentiated).  `exported_program` stores the lowered
program (StableHLO, serialised by `jax.export`) under `<compilation cache>/exported/`, so
that a later process deserialises it in milliseconds and only compiles it, which the
compilation cache then answers.

The file name is a hash of everything the program depends on: the structure and static
values of the arguments (a device mesh among them), the shapes, dtypes and multi-device
shardings of the arrays, the source of jaxbrach and the versions of jax, jaxlib, equinox,
diffrax, optimistix and lineax.  Array *values* are arguments of the stored program.
Compiled with the same XLA options as `_jit.jit`, the stored program gives bit-identical
results (tested, on one device and sharded over two).  Any failure to store or load falls
back to tracing, with a `RuntimeWarning` that says why (a program that cannot be exported is
not tried again in the same process).  Only active when the compilation cache is on (the
command line, or `jaxbrach.enable_compilation_cache()`); JAXBRACH_EXPORTED=off switches it
off.  The keys, the output skeletons and the atomic writes serve `infra.stored` too, which
keeps *compiled* programs under `<compilation cache>/programs/`.

A program is traced for export inside `own_error_mode()` (`jaxbrach._compat.error_mode`):
its checks are NaN checks, as in `jit`, and stay so in the file.  Third in the chain
`jit` -> `stored` -> `exported` -> `disk`, `xla_options`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from .._compat.error_mode import own_error_mode
from .disk import read_own_bytes, store_root
from .xla_options import XLA_OPTIONS

_PACKAGES = ("jax", "jaxlib", "equinox", "diffrax", "optimistix", "lineax")
_LOADED: dict[str, _Stored] = {}  # key -> program, so that a process loads each once
_UNEXPORTABLE: set[str] = set()  # keys whose export failed: traced as usual, not retried


def exported_dir() -> Path | None:
    """Where traced programs are kept (the search's chunk program): `exported/` in the
    compilation cache's folder, or None (the cache is off, or JAXBRACH_EXPORTED=off)."""
    root = store_root()
    return None if root is None else root / "exported"


@functools.cache
def _code_fingerprint() -> str:
    h = hashlib.sha256()
    package = Path(__file__).resolve().parent.parent  # the whole package, every room
    for f in sorted(package.rglob("*.py")):
        h.update(f.relative_to(package).as_posix().encode())
        h.update(f.read_bytes())
    for pkg in _PACKAGES:
        try:
            h.update(f"{pkg}={importlib.metadata.version(pkg)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(pkg.encode())
    h.update(repr(sorted(XLA_OPTIONS.items())).encode())
    return h.hexdigest()


def _spec(x) -> jax.ShapeDtypeStruct:
    """Shape and dtype, and the sharding of an array spread over several devices."""
    dtype = x.dtype if hasattr(x, "dtype") else np.asarray(x).dtype
    sharding = getattr(x, "sharding", None)
    if not isinstance(sharding, jax.sharding.NamedSharding) or len(sharding.device_set) < 2:
        sharding = None
    return jax.ShapeDtypeStruct(np.shape(x), dtype, sharding=sharding)


def program_key(name: str, args: tuple) -> str:
    """A hash of what the program traced from `args` depends on (not the array values)."""
    dynamic, static = eqx.partition(args, eqx.is_array)
    h = hashlib.sha256(_code_fingerprint().encode())
    h.update(name.encode())
    h.update(str(jax.tree.structure(args)).encode())
    h.update(repr(jax.tree.leaves(static)).encode())
    for leaf in jax.tree.leaves(dynamic):
        spec = _spec(leaf)
        h.update(f"{spec.shape}{spec.dtype}{spec.sharding}".encode())
    h.update(jax.default_backend().encode())
    return h.hexdigest()[:32]


def spread_over_devices(args: tuple) -> bool:
    """Whether an array of `args` is sharded over several devices."""
    return any(_spec(x).sharding is not None for x in array_leaves(args))


def _warn(message: str) -> None:
    warnings.warn(f"jaxbrach.infra.exported: {message}", RuntimeWarning, stacklevel=3)


def array_leaves(args: tuple) -> list:
    return jax.tree.leaves(eqx.filter(args, eqx.is_array))


class _Stored:
    """A stored program with `fn`'s calling convention: `.lower(*args).compile()` gives a
    function of the same `args` (their arrays go in, the rest is baked in)."""

    def __init__(self, jitted):
        self._jitted = jitted

    def lower(self, *args) -> _StoredLowered:
        return _StoredLowered(self._jitted.lower(*array_leaves(args)))


class _StoredLowered:
    def __init__(self, lowered):
        self._lowered = lowered

    def compile(self) -> Callable:
        compiled = self._lowered.compile()
        return lambda *args: compiled(*array_leaves(args))


class _Hole:
    """Where an array of a stored program's output goes back in its skeleton."""


def _flatten_out(out) -> tuple[list, object]:
    """The arrays of an output and its skeleton: the output itself with `_Hole`s for its
    arrays, pickled as objects (a pickled PyTreeDef loses equinox's static fields)."""
    leaves, treedef = jax.tree.flatten(out)
    arrays = [x for x in leaves if eqx.is_array(x)]
    holes = [_Hole() if eqx.is_array(x) else x for x in leaves]
    return arrays, jax.tree.unflatten(treedef, holes)


def unflatten_out(skeleton, arrays) -> object:
    leaves, treedef = jax.tree.flatten(skeleton)
    it = iter(arrays)
    return jax.tree.unflatten(treedef, [next(it) if isinstance(x, _Hole) else x for x in leaves])


def _load(path: Path):
    """The exported program in a stored file, or None (warned) where it cannot be read."""
    try:
        return jax.export.deserialize(bytearray(read_own_bytes(path)))
    except Exception as e:  # noqa: BLE001  (unreadable, damaged or foreign: trace anew)
        _warn(
            f"cannot load the stored program {path} ({type(e).__name__}: {e}); "
            "tracing it anew and storing it again"
        )
        return None


def store_file(path: Path, name: str, data: bytes) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        os.chmod(tmp, 0o600)  # this user's alone (`disk.read_own_bytes` loads no other)
        os.replace(tmp, path)  # atomic: a concurrent reader sees all or nothing
    except OSError as e:  # a read-only or full disk: use it, but only in this process
        _warn(
            f"cannot store the program {name!r} in {path.parent} ({e}); a later process "
            "traces it again"
        )
        with contextlib.suppress(OSError):  # (warned above)
            tmp.unlink(missing_ok=True)


def flat_function(fn: Callable, args: tuple, flat_out: bool = True):
    """`fn` at `args` as a function of their array leaves alone: (that function, the
    leaves' specs, a list that receives the output's skeleton when it is traced).  With
    `flat_out`, the function returns the output's arrays (`_flatten_out`)."""
    dynamic, static = eqx.partition(args, eqx.is_array)
    leaves, treedef = jax.tree.flatten(dynamic)
    skeleton = []

    def flat(*xs):
        out = fn(*eqx.combine(jax.tree.unflatten(treedef, xs), static))
        if not flat_out:
            return out
        arrays, skel = _flatten_out(out)
        skeleton.append(skel)
        return arrays

    return flat, [_spec(x) for x in leaves], skeleton


def exported_program(name: str, fn: Callable, args: tuple) -> _Stored | None:
    """`fn` traced at `args` from the on-disk store, storing it first if it is not there
    yet; use it as a jitted `fn`: `.lower(*args).compile()(*args)`.

    Returns None when the compilation cache is off or the program cannot be stored (then
    use the jitted `fn` as usual).
    """
    folder = exported_dir()  # looked up at each call (tests point it elsewhere)
    if folder is None:
        return None
    key = program_key(name, args)
    if key in _LOADED:
        return _LOADED[key]
    if key in _UNEXPORTABLE:
        return None
    path = folder / f"{name}-{key}.bin"
    exported = _load(path) if path.exists() else None
    if exported is None:
        flat, specs, _ = flat_function(fn, args, flat_out=False)
        try:
            with own_error_mode():
                exported = jax.export.export(jax.jit(flat))(*specs)
            data = exported.serialize()
        except Exception as e:  # noqa: BLE001  (jax.export refuses many things: trace)
            _UNEXPORTABLE.add(key)
            _warn(
                f"cannot export the program {name!r} ({type(e).__name__}: {e}); it is "
                "traced as usual in every process"
            )
            return None
        store_file(path, name, data)
    _LOADED[key] = _Stored(jax.jit(exported.call, compiler_options=XLA_OPTIONS))
    return _LOADED[key]
