"""An interruptible search: its finished chunks kept (in memory and on disk), resumed later.

A search with an output folder records, in that folder,
- `search-progress.json`: the search's definition (model and its parameters, gait, the
  guesses' grid, box and seed, the rows per chunk, a hash of the guesses), written once
  at the start (`files.atomic`);
- `search-chunks/chunk-NNNNNN.npz`: the raw batch results of chunk NNNNNN (every field of
  `BatchResult` for its rows), written the moment the chunk finishes (a temporary file,
  then a rename: a file there is always whole).
So even a SIGKILL loses at most the chunks that were running.  `--resume` checks that the
definition is the same, loads the chunks present and runs only the others; the
deduplication and polish always run over every finished chunk (interrupted: over those
finished so far), so a resumed search gives the solutions of an uninterrupted one.  A
finished search removes both.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .batch import BatchResult

PROGRESS_FORMAT = "jaxbrach-search-progress/1"
PROGRESS_FILE = "search-progress.json"
CHUNK_DIR = "search-chunks"
FIELDS = ("params", "residual", "steps", "code", "t_release", "t_section", "y_section")


class ResumeError(ValueError):
    """The folder holds no resumable search, or another search than this one (one line)."""


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    """np.savez to a temporary file beside `path`, then a rename (no fsync: a killed
    process loses nothing the kernel has; a power cut may lose the last chunks)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:  # an interrupt or a full disk: leave no temporary file behind
        Path(tmp).unlink(missing_ok=True)
        raise


def _first_difference(stored: dict, current: dict) -> str | None:
    """The first field (in `current`'s order) whose value differs, else None."""
    for key in list(current) + [k for k in stored if k not in current]:
        if stored.get(key) != current.get(key):
            return key
    return None


class SearchProgress:
    """The finished chunks of one search (chunk index -> tuple of `FIELDS` arrays).

    folder None: in memory only (a search without --out).  Else the files above; with
    `resume` the folder's record is checked against `definition` (ResumeError naming the
    first differing field) and its chunks loaded."""

    def __init__(self, folder, definition: dict, *, resume: bool = False):
        self.definition = json.loads(json.dumps(definition))  # as stored: lists, floats
        self.folder = None if folder is None else Path(folder)
        self._mem: dict[int, tuple] = {}
        self.finished: set[int] = set()
        if self.folder is None:
            return
        if resume:
            self._load()
        else:
            self._start()

    # ------------------------------------------------------------------ files
    @property
    def _chunk_dir(self) -> Path:
        return self.folder / CHUNK_DIR

    def _chunk_path(self, i: int) -> Path:
        return self._chunk_dir / f"chunk-{i:06d}.npz"

    def _start(self) -> None:
        from ..files.atomic import write_json_atomic

        self._remove_chunks()
        self._chunk_dir.mkdir(parents=True, exist_ok=True)
        doc = {"format": PROGRESS_FORMAT, "definition": self.definition}
        write_json_atomic(self.folder / PROGRESS_FILE, doc)

    def _load(self) -> None:
        path = self.folder / PROGRESS_FILE
        try:
            doc = json.loads(path.read_text())
        except FileNotFoundError:
            raise ResumeError(
                f"--resume: {self.folder} holds no interrupted search (no {PROGRESS_FILE}); "
                "run without --resume to start one"
            ) from None
        except (OSError, json.JSONDecodeError) as e:  # unreadable or broken by hand
            raise ResumeError(f"--resume: cannot read {path} ({e})") from None
        if not isinstance(doc, dict) or doc.get("format") != PROGRESS_FORMAT:
            raise ResumeError(f"--resume: {path} is not a {PROGRESS_FORMAT} file")
        stored = doc.get("definition") or {}
        key = _first_difference(stored, self.definition)
        if key is not None:
            raise ResumeError(
                f"--resume: {self.folder} holds another search: {key} is "
                f"{json.dumps(stored.get(key))} there, {json.dumps(self.definition.get(key))} "
                "here (give the same arguments, or drop --resume to start afresh)"
            )
        self._chunk_dir.mkdir(parents=True, exist_ok=True)
        self.rescan()

    def rescan(self) -> None:
        """Count every chunk file in the folder as finished (a file there is always whole):
        an interrupt that lands between a chunk's rename and its `add` bookkeeping leaves
        the file, and the record must name it."""
        if self.folder is None or not self._chunk_dir.is_dir():
            return
        for f in sorted(self._chunk_dir.glob("chunk-*.npz")):
            self.finished.add(int(f.stem.removeprefix("chunk-")))

    def _remove_chunks(self) -> None:
        """Remove this folder's chunk files (ours by name) and their folder."""
        if not self._chunk_dir.is_dir():
            return
        for f in self._chunk_dir.glob("chunk-*.npz"):
            f.unlink(missing_ok=True)
        with contextlib.suppress(OSError):  # not empty: someone else's files; leave it
            self._chunk_dir.rmdir()

    def clear(self) -> None:
        """The search is complete: remove its progress record."""
        if self.folder is not None:
            self._remove_chunks()
            (self.folder / PROGRESS_FILE).unlink(missing_ok=True)

    # ----------------------------------------------------------------- chunks
    def get(self, i: int) -> tuple:
        if self.folder is None:
            return self._mem[i]
        path = self._chunk_path(i)
        try:
            with np.load(path) as z:
                return tuple(z[k] for k in FIELDS)
        except (OSError, ValueError, KeyError) as e:  # changed by hand: not ours to guess
            raise ResumeError(
                f"--resume: cannot read {path} ({e}); delete it to rerun it"
            ) from None

    def done(self) -> dict[int, tuple]:
        """The finished chunks' results (for `batch_newton(done=...)`)."""
        return {i: self.get(i) for i in sorted(self.finished)}

    def add(self, i: int, results) -> None:
        """Record finished chunk i (called as each chunk finishes)."""
        results = tuple(np.asarray(x) for x in results)
        if self.folder is None:
            self._mem[i] = results
        else:
            _write_npz_atomic(self._chunk_path(i), dict(zip(FIELDS, results, strict=True)))
        self.finished.add(i)

    def batch_result(self, guesses, chunk_rows: int, **meta) -> tuple[np.ndarray, BatchResult]:
        """(guesses, BatchResult) of the finished chunks' rows, in guess order (at least
        one chunk finished); `meta`: BatchResult's devices, strategy, compile_s, ..."""
        order = sorted(self.finished)
        parts = [self.get(i) for i in order]
        rows = [
            np.arange(i * chunk_rows, i * chunk_rows + len(p[3]))
            for i, p in zip(order, parts, strict=True)
        ]
        fields = [np.concatenate([p[k] for p in parts]) for k in range(len(FIELDS))]
        return np.asarray(guesses)[np.concatenate(rows)], BatchResult(*fields, **meta)
