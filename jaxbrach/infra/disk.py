"""Stored programs loaded ahead of their calls, and the hints that say which.

A warm `jaxbrach solve` spends most of its time in two things done one after the other:
importing jaxbrach with equinox, diffrax and optimistix (~0.7 s after jax's own 0.5 s), and
deserialising the compiled programs it then calls (`infra.stored`: ~1.5 s of CPU on two
cores, the verification's stride map alone ~0.7 s).  This module needs only jax, so a
command can start the loads first and import the rest while XLA deserialises (with
Python's lock released) on two background threads:

* `start(tag)` reads the hint of the command `tag` (the command line with its numbers
  blanked out, `cli.main`): the file names of the stored programs the same command used
  last time, and loads them ahead (`load_ahead`);
* a call of a `jit(store=...)` function takes a program loaded ahead (`take`) only when
  its own key names that file, so a stale hint costs only the time it wasted;
* `remember(tag, names)` writes the hint at the end of the command, where it changed.

The hints live beside the programs, under `<compilation cache>/programs/hints/`, one for
each command and kind of device.  The folders themselves (`store_root`, `programs_dir`) are
here, at the bottom of the chain `jit` -> `stored` -> `exported` -> `ahead`, `xla_options`.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import stat
import threading
from concurrent.futures import Future
from pathlib import Path

import jax

from .._compat import error_mode as _error_mode  # noqa: F401  (see below)
from .._compat import lapack

# `_compat.error_mode` creates its JAX user context when it is imported, which must not
# happen while other threads call JAX: imported here, before this module starts threads.

_AHEAD: dict[str, Future] = {}  # file name -> its program, loaded ahead
_USED: dict[str, None] = {}  # file names of the programs this process called, in order
_FIRST = [0]  # the first of them that the command being run called (`start`)
_TAKEN: set[str] = set()  # those taken loaded ahead


def store_root() -> Path | None:
    """The compilation cache's folder, or None: the cache is off or JAXBRACH_EXPORTED=off."""
    if os.environ.get("JAXBRACH_EXPORTED", "").lower() in ("off", "0", "false", "none"):
        return None
    path = jax.config.jax_compilation_cache_dir
    return Path(path) if path else None


def programs_dir() -> Path | None:
    """Where compiled programs are kept (`infra.stored`: `jit(store=...)`)."""
    root = store_root()
    return None if root is None else root / "programs"


def default_device():
    """The device an uncommitted program runs on (this process's first, in a multi-process
    run)."""
    device = jax.config.jax_default_device
    if isinstance(device, str):  # a platform name
        return jax.local_devices(backend=device)[0]
    return device or jax.local_devices()[0]


def initialize_lapack() -> None:
    """Before each load, on CPU only: jaxlib's LAPACK function pointers, which a process
    that only loads programs lacks (jax-ml/jax#28908, `jaxbrach._compat.lapack`)."""
    if default_device().platform == "cpu":
        lapack.initialize()


class ForeignFile(OSError):
    """A stored program that this user did not write, or that other users could have
    changed: it is not loaded (a pickle runs code as it loads), but built anew."""


def read_own_bytes(path: Path) -> bytes:
    """The bytes of a stored file that only this user can have written: owned by this
    user, not writable by the group or others, not a symbolic link (checked on the open file
    itself, so it cannot be swapped between the check and the read).  Stored files are
    written so (`exported.store_file`: mode 0o600); where the system has no user ids
    (Windows) the folder's permissions are all there is.

    Raises:
        ForeignFile: the file is another user's, writable by others or a link.
        OSError: it cannot be read.
    """
    if not hasattr(os, "getuid"):  # no owners to compare
        return path.read_bytes()
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if st.st_uid != os.getuid():
            raise ForeignFile(f"it belongs to another user (uid {st.st_uid})")
        if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise ForeignFile(f"other users may write to it (mode {stat.S_IMODE(st.st_mode):#o})")
        return f.read()


def deserialize(path: Path) -> tuple:
    """The compiled program in a stored file (`infra.stored`) and its output's skeleton,
    still pickled (bytes) in files written since 22 December 2026, so that this part needs
    jax alone (the object itself in older files).  Only a file this user wrote is unpickled
    (`read_own_bytes`)."""
    from jax.experimental import serialize_executable

    blob, in_tree, out_tree, skeleton = pickle.loads(read_own_bytes(path))
    initialize_lapack()
    compiled = serialize_executable.deserialize_and_load(
        blob, in_tree, out_tree, execution_devices=[default_device()]
    )
    return compiled, skeleton


def load_ahead(folder: Path, names: list[str]) -> None:
    """Start deserialising the stored programs `names` (file names in `folder`) on two
    background threads, the largest alone on one, the others in the order given.  Nothing
    is traced and no key is checked here (see `take`)."""
    paths = [folder / n for n in dict.fromkeys(names) if n not in _AHEAD and n not in _USED]
    paths = [p for p in paths if p.is_file()]
    if not paths:
        return
    for p in paths:
        _AHEAD[p.name] = Future()
    largest = max(paths, key=lambda p: p.stat().st_size)
    for group in ([largest], [p for p in paths if p != largest]):
        if group:
            work = [(p, _AHEAD[p.name]) for p in group]
            threading.Thread(target=_load, args=(work,), name="jaxbrach-ahead", daemon=True).start()


def _load(work: list[tuple[Path, Future]]) -> None:
    for path, future in work:
        if not future.set_running_or_notify_cancel():  # its caller loads it itself
            continue
        try:
            future.set_result(deserialize(path))
        except Exception as err:  # noqa: BLE001  (its caller loads it again, and warns)
            future.set_exception(err)


def take(name: str) -> tuple | None:
    """The program and skeleton of the file `name` loaded ahead (waiting for a load under
    way), or None: not loaded ahead, not started yet (then the caller loads it: no wait
    behind the other loads), or failed (the caller loads it again and says why).  Called
    by `infra.stored` once per program and process: the program's use is noted (`used`)."""
    _USED[name] = None
    future = _AHEAD.pop(name, None)
    if future is None or future.cancel() or future.exception() is not None:
        return None
    _TAKEN.add(name)
    return future.result()


def used() -> list[str]:
    """The file names of the stored programs this process has called, in order."""
    return list(_USED)


def _hint_file(folder: Path, tag: str) -> Path:
    """The hint of `tag` on this kind of device (a cache folder shared between a laptop and
    a GPU machine keeps one for each: their programs differ)."""
    device = default_device()
    key = f"{tag}|{device.platform}:{device.device_kind}"
    return folder / "hints" / f"{hashlib.sha256(key.encode()).hexdigest()[:24]}.txt"


def hinted(tag: str) -> list[str]:
    """The program file names the hint of `tag` lists ([] without one)."""
    folder = programs_dir()
    if folder is None:
        return []
    try:
        lines = _hint_file(folder, tag).read_text().splitlines()
    except (OSError, UnicodeDecodeError):  # no hint yet (or an unreadable one): none
        return []
    return [n for n in lines[1:] if n.endswith(".bin") and "/" not in n]


def start(tag: str) -> None:
    """Load the programs the hint of `tag` lists ahead (`load_ahead`), and start counting
    the programs called for `remember` (a command run in a process that has run others
    before it: those it calls again are already there, and are not counted)."""
    _FIRST[0] = len(_USED)
    folder = programs_dir()
    names = hinted(tag)
    if folder is not None and names:
        load_ahead(folder, names)


def remember(tag: str) -> None:
    """Write the hint of `tag`: the programs this process called, in the order of their
    use (`used`; a first line with the tag itself, for whoever reads the folder).
    Unchanged, or not writable: nothing is written (a hint only saves time)."""
    folder, names = programs_dir(), used()[_FIRST[0] :]
    if folder is None or not names or hinted(tag) == names:
        return
    path = _hint_file(folder, tag)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text("\n".join([tag, *names]) + "\n")
        os.replace(tmp, path)  # atomic: a concurrent reader sees all or nothing
    except OSError:  # a read-only cache: the next process loads its programs when called
        with contextlib.suppress(OSError):  # (nothing was written)
            tmp.unlink(missing_ok=True)
