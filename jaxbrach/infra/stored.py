"""Top-level calls of a `jit(store=NAME)` function through its stored, compiled program.

`jaxbrach solve` is one short process.  Tracing and lowering its programs (the Newton
solve, the family Jacobian, the verification's stride map and stride segments) took ~6 of
its 8 s with a warm compilation cache; loading them as traced programs (`jax.export`) and
letting the compilation cache answer XLA still cost ~0.2-0.5 s of lowering and cache-key
hashing per program.  So a function decorated `@jit(store="name")`, called at top level
with the compilation cache on, runs a *compiled executable* kept on disk under
`<compilation cache>/programs/` (`jax.experimental.serialize_executable`): the first call
traces, compiles and stores it; a later process deserialises it (no tracing, no lowering)
and keeps it for the rest of the process, one program per key (`exported.program_key`:
argument structure, static values, array shapes and dtypes, the source, the versions;
and `_placement`: the device kind, the host CPU's instruction set, the device and the
process layout).
Results are bit-identical to the traced program's (tests/test_warm_start.py).

`preload` loads programs on a background thread, so that a command can have its later
programs ready while it runs its first (XLA deserialises with Python's lock released:
on two cores the loads overlap the solve).  A call of a program being loaded waits for
that load instead of starting its own, and one not yet started is built by its caller.

A stored program that cannot be read, or that this user did not write (a pickle runs code
as it loads: `disk.read_own_bytes` loads only a file owned by this user and writable by no
one else, as every stored file is written), is compiled anew and stored again, with one
`RuntimeWarning` that says why; one that cannot be stored (its arguments are spread over
several devices, or XLA cannot serialise it) runs as the plain jitted function.  With the
cache off (or JAXBRACH_EXPORTED=off) the function is the plain `jit`.

A program is traced inside `own_error_mode()` (`jaxbrach._compat.error_mode`), on whatever
thread builds it (the preload worker too), so its checks are NaN checks, as in `jit`; a
loaded program is not traced and keeps the checks it was stored with.  Second in the chain
`jit` -> `stored` -> `exported` -> `disk`, `xla_options`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import pickle
import platform
import queue
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

import jax

from .._compat.error_mode import own_error_mode
from .._compat.fresh_compile import fresh_compile
from . import disk as _disk
from . import exported as _exported
from .disk import default_device
from .xla_options import XLA_OPTIONS

_COMPILED: dict[str, Callable] = {}  # key -> compiled program of this process
_UNSTORABLE: set[str] = set()  # keys whose program cannot be stored: traced as usual
_LOCKS: dict[str, threading.Lock] = {}  # key -> held while that program is being loaded
_GUARD = threading.Lock()  # guards _LOCKS and the preload worker
_JOBS: queue.Queue = queue.Queue()  # (name, jitted, args) for the preload worker (.join())
_WORKER: list[threading.Thread] = []


def _positional(fun: Callable, args: tuple, kwargs: dict) -> tuple:
    """args and kwargs as one positional tuple, defaults filled in (the program's key)."""
    if not kwargs and len(args) == fun.__code__.co_argcount:
        return args
    bound = inspect.signature(fun).bind(*args, **kwargs)
    bound.apply_defaults()
    return bound.args


def call_stored(name: str, jitted, args: tuple, kwargs: dict):
    """`jitted(*args, **kwargs)` at top level, through the stored program `name`."""
    args = _positional(jitted.__wrapped__, args, kwargs)
    return _program(name, jitted, args)(*args)


def _program(name: str, jitted, args: tuple) -> Callable:
    """The compiled program of `jitted` at `args`: this process's, the stored one, or new."""
    folder = _disk.programs_dir()
    if folder is None:
        return jitted._options
    key = f"{folder}:{_exported.program_key(name, args)}{_placement()}"
    compiled = _COMPILED.get(key)
    if compiled is not None:
        return compiled
    with _GUARD:
        lock = _LOCKS.setdefault(key, threading.Lock())
    with lock:  # a program being loaded on another thread (`preload`) is waited for
        compiled = _COMPILED.get(key)
        if compiled is None:
            compiled = _COMPILED[key] = _load_or_build(folder, name, jitted, args, key)
    return compiled


def _placement() -> str:
    """Where a compiled program is valid, as a key suffix: the device kind, the host CPU's
    instruction set (a cache folder shared between machines) and the device (an executable
    names its device: one built for device 0 does not load on process 1's device of a
    `jax.distributed` run, KeyError: 0).  The device's id says which process of a cluster
    it is (CPU: 2048 x the process index), so a single-process program is process 0's too,
    and the processes of clusters of any size share theirs.  Traced programs (`exported`)
    are portable and keyed without it."""
    device = default_device()
    layout = f"{_host_fingerprint(device)}:{device.id}"
    return "-" + hashlib.sha256(layout.encode()).hexdigest()[:12]


@functools.cache
def _host_fingerprint(device) -> str:
    text = f"{device.platform}:{device.device_kind}:{device.client.platform_version}"
    if device.platform == "cpu":
        with contextlib.suppress(OSError):  # not Linux: the processor name only
            lines = Path("/proc/cpuinfo").read_text().splitlines()
            text += next((ln for ln in lines if ln.startswith("flags")), "")
        text += platform.processor()
    return text


def preload(jitted, *args, **kwargs) -> None:
    """Load (or build) the stored program that `jitted(*args, **kwargs)` would run, on a
    background thread; nothing runs.  The arrays of `args` only give shapes and dtypes.
    A failure costs only the time: it is warned about and the program is loaded again
    where it is first called."""
    name = jitted._store
    if name is None or _disk.programs_dir() is None:
        return
    _JOBS.put((name, jitted, _positional(jitted.__wrapped__, args, kwargs)))
    with _GUARD:
        if not _WORKER:
            _WORKER.append(threading.Thread(target=_work, name="jaxbrach-preload"))
            _WORKER[0].start()


def _work() -> None:
    """The preload worker.  It is not a daemon: a daemon thread still inside XLA when the
    interpreter tears down crashes the process (exit 134 "FATAL: exception not rethrown",
    or a segmentation fault), as a script or a test session did that ended while a program
    it no longer needed was compiling.  Once the main thread has finished, the program
    being built is finished and stored, the preloads not started are dropped, and the
    worker ends (the console script leaves with `os._exit` and never waits)."""
    main = threading.main_thread()
    while True:
        try:
            name, jitted, args = _JOBS.get(timeout=0.1)
        except queue.Empty:
            if main.is_alive():
                continue
            return
        try:
            if main.is_alive():
                _program(name, jitted, args)
        except Exception as err:  # noqa: BLE001  (a preload only: the caller loads it again)
            warnings.warn(
                f"jaxbrach: loading the program {name!r} in the background failed "
                f"({type(err).__name__}: {err}); it is loaded when first needed",
                RuntimeWarning,
                stacklevel=2,
            )
        finally:
            _JOBS.task_done()


def program_path(folder: Path, name: str, key: str) -> Path:
    """The file of the stored program `name` with `key` (`_program`'s) in `folder`."""
    return folder / f"{name}-{key.rsplit(':', 1)[-1]}.bin"


def _load_or_build(folder: Path, name: str, jitted, args: tuple, key: str) -> Callable:
    path = program_path(folder, name, key)
    if key in _UNSTORABLE or _exported.spread_over_devices(args):
        return jitted._options
    with _disk.building(path):  # another process building it: wait, then load its file
        if path.exists():
            loaded = _load(path)
            if loaded is not None:
                return loaded
        return _build_and_store(path, name, jitted, args, key)


def _build_and_store(path: Path, name: str, jitted, args: tuple, key: str) -> Callable:
    try:
        compiled, data = _build(jitted.__wrapped__, args, key.rsplit(":", 1)[-1])
    except Exception as err:  # noqa: BLE001  (XLA refuses to serialise some programs)
        _UNSTORABLE.add(key)
        warnings.warn(
            f"jaxbrach: cannot store the program {name!r} ({type(err).__name__}: {err}); "
            "it is traced as usual in every process",
            RuntimeWarning,
            stacklevel=6,
        )
        return jitted._options
    _exported.store_file(path, name, data)
    return compiled


def _build(fn: Callable, args: tuple, key: str) -> tuple[Callable, bytes]:
    """Trace and compile `fn` at `args` (array leaves in, output arrays out): the program
    as `fn`'s callable and its serialised executable with the output's skeleton."""
    from jax.experimental import serialize_executable

    flat, specs, skeleton = _exported.flat_function(fn, args)
    with own_error_mode():
        lowered = jax.jit(flat).lower(*specs)
    compiled = _fresh_compile(lowered, key)
    blob, in_tree, out_tree = serialize_executable.serialize(compiled)
    data = pickle.dumps((blob, in_tree, out_tree, skeleton[0]))
    return _calling(compiled, skeleton[0]), data


def _fresh_compile(lowered, key: str):
    """`lowered.compile(XLA_OPTIONS)`, compiled by XLA, not loaded from the compilation
    cache: jaxlib 0.10.2 serialises a cache-loaded executable without its kernels
    (`jaxbrach._compat.fresh_compile`)."""
    return fresh_compile(lowered, key, XLA_OPTIONS)


def _load(path: Path) -> Callable | None:
    """The stored program at `path`, or None (warned) where it cannot be loaded."""
    try:
        compiled, skeleton = _disk.deserialize(path)
    except Exception as err:  # noqa: BLE001  (unreadable, damaged or foreign: build anew)
        warnings.warn(
            f"jaxbrach: cannot load the stored program {path} ({type(err).__name__}: "
            f"{err}); compiling it anew and storing it again",
            RuntimeWarning,
            stacklevel=5,
        )
        return None
    return _calling(compiled, skeleton)


def _calling(compiled, skeleton) -> Callable:
    """The compiled flat program with `fn`'s calling convention and output."""
    return lambda *args: _exported.unflatten_out(skeleton, compiled(*_exported.array_leaves(args)))
