"""Where the stored programs live, and how a stored file is read back.

The folders (`store_root`, `programs_dir`) are under the compilation cache's folder; a
stored file is read only where this user wrote it (`read_own_bytes`: a pickle runs code as
it loads), and deserialised with jax alone (`deserialize`); `building` keeps two processes
from compiling the same program at once.  The bottom of the chain `jit`
-> `stored` -> `exported` -> `disk`, `xla_options`.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import stat
from collections.abc import Iterator
from pathlib import Path

import jax

from .._compat import lapack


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


@contextlib.contextmanager
def building(path: Path) -> Iterator[None]:
    """Held while this process looks for, or compiles and stores, the program at `path`: a
    second process that wants the same program waits here and then loads the file the first
    stored, instead of compiling it too (the processes of a `--distributed` run on one
    machine, two notebooks, a command beside a notebook; on two cores a second compile took
    as long again and slowed the first).  An advisory lock (`fcntl.flock`) on
    `<path>.lock`, which the operating system releases when its holder ends, killed or not.
    Where there is no `fcntl` (Windows), or the lock file cannot be made (a read-only
    folder), nothing is held: each process compiles for itself, as before."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no advisory locks; processes compile for themselves
        yield
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path.with_suffix(".lock"), os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:  # a read-only cache folder: nothing to lock, nothing stored either
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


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
    """The compiled program in a stored file (`infra.stored`) and its output's skeleton.
    Only a file this user wrote is unpickled (`read_own_bytes`)."""
    from jax.experimental import serialize_executable

    blob, in_tree, out_tree, skeleton = pickle.loads(read_own_bytes(path))
    initialize_lapack()
    compiled = serialize_executable.deserialize_and_load(
        blob, in_tree, out_tree, execution_devices=[default_device()]
    )
    return compiled, skeleton
