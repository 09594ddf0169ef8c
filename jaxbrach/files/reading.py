"""Reading an input file, every way it can fail as one line (`ValueError`): missing, a
folder, unreadable, too large, not UTF-8, not JSON, nested too deeply.  Imports no JAX,
so the command line checks its input files before it starts JAX (`check_readable`)."""

from __future__ import annotations

import json
import os
from pathlib import Path

MAX_BYTES = 256 * 2**20  # the largest input read (a 1000-point branch file is ~2 MB)


def check_readable(path, what: str = "solution") -> Path:
    """`path` as a Path if it names a regular file of at most MAX_BYTES that this process
    may read; otherwise ValueError, one line naming the file and what is wrong."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ValueError(f"no such {what} file: {path}") from None
    except NotADirectoryError:  # a/b where a is a file
        raise ValueError(f"no such {what} file: {path} (a file stands where a folder is)") from None
    if p.is_dir():
        raise ValueError(f"{path} is a folder, not a {what} file")
    if not p.is_file():
        raise ValueError(f"{path} is not a regular file (a {what} file is JSON text)")
    if st.st_size > MAX_BYTES:
        raise ValueError(
            f"{path} is {st.st_size / 2**20:.0f} MiB: larger than any {what} file "
            f"(at most {MAX_BYTES // 2**20} MiB are read)"
        )
    if not os.access(p, os.R_OK):
        raise ValueError(_denied(path, what))
    return p


def _denied(path, what: str) -> str:
    return f"{path}: permission denied (this user may not read the {what} file)"


def read_json_file(path, what: str = "solution"):
    """The JSON document in `path`.

    Raises:
        ValueError: one line: "no such {what} file", "is a folder", too large, not UTF-8,
            "is not JSON (...)" or nested too deeply."""
    p = check_readable(path, what)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path} is not a {what} file: not UTF-8 text (byte {e.start})") from None
    except PermissionError:
        raise ValueError(_denied(path, what)) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not JSON ({e})") from None
    except RecursionError:
        raise ValueError(f"{path} is not a {what} file: its JSON is nested too deeply") from None
