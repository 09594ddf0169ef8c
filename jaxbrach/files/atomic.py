"""Files written whole or not at all: a temporary file beside the target, then a rename."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def write_text_atomic(path, text: str) -> str:
    """Write `text` to `path` so that a reader (or a crash) never sees half a file.

    The text goes to a temporary file in the target's folder (created if missing), is
    flushed to disk, then renamed over the target (`os.replace`: atomic on POSIX and
    Windows within one file system).  Returns the path written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # an interrupt or a full disk: leave no temporary file behind
        Path(tmp).unlink(missing_ok=True)
        raise
    return str(path)


def write_json_atomic(path, doc, indent: int | None = 2) -> str:
    """`write_text_atomic` of a JSON document (non-finite numbers refused: clean them first)."""
    return write_text_atomic(path, json.dumps(doc, indent=indent, allow_nan=False) + "\n")
