"""Per-item results of a batched job to process 0 (`continue FILE... --distributed`, `simulate
--grid ... --distributed`): every process computes its `share` of the n items (rows p, p +
P, ...), hands them to process 0 as JSON through the runtime's key-value store
(`Cluster.send`, `Cluster.gather`: liveness and failures as for a search), and process 0
puts them back in item order.

    cluster.agree(job_digest("simulate", what, files))
    rows = share(n, cluster.process_id, cluster.num_processes)
    items = gather_items(cluster, n, [work(i) for i in rows], meta)   # None but on process 0

The items are JSON values (dicts of numbers, strings, lists): floats go through `repr`
and back, so process 0 gets exactly the numbers the others computed (NaN and infinities
too); numpy scalars and arrays are turned into Python numbers and lists.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .cluster import Cluster, PeerLost, share

_KEY = "items"  # the one array of a sent result: the items' JSON text, as bytes


def _plain(x):
    """A numpy value as the Python value JSON takes (`json.dumps`' default)."""
    if isinstance(x, np.ndarray | np.generic):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON")


def _encode(items: list) -> dict:
    text = json.dumps(items, default=_plain)  # NaN and inf as their JSON extensions
    return {_KEY: np.frombuffer(text.encode(), np.uint8)}


def _decode(arrays: dict) -> list:
    return json.loads(arrays[_KEY].tobytes().decode())


def job_digest(command: str, what: dict, files=()) -> str:
    """A digest of what decides a job's results: the command, `what` (its arguments that
    matter, JSON) and the contents of its input files (not their paths: they may be
    elsewhere on another host)."""
    h = hashlib.sha256(json.dumps([command, what], sort_keys=True, default=repr).encode())
    for f in files:
        h.update(hashlib.sha256(Path(f).read_bytes()).digest())
    return h.hexdigest()


def gather_items(cluster: Cluster, n: int, mine: list, meta: dict | None = None) -> list | None:
    """Process 0: the n items of every process in item order (its own, `mine`, for the rows
    `share(n, 0, P)`), waiting for the others (PeerLost if one fails or falls silent, or
    sends a wrong number of items).  Another process: send `mine` (and `meta`, JSON) to
    process 0 and return None."""
    rows = share(n, cluster.process_id, cluster.num_processes)
    if len(mine) != len(rows):
        raise ValueError(f"{len(mine)} items for the {len(rows)} rows of this process")
    if not cluster.is_main:
        cluster.send(_encode(mine), dict(meta or {}, rows=len(rows)))
        return None
    out: list = [None] * n
    for k, item in zip(rows, mine, strict=True):
        out[k] = item
    for p, (arrays, _header) in sorted(cluster.gather().items()):
        theirs, rows = _decode(arrays), share(n, p, cluster.num_processes)
        if len(theirs) != len(rows):
            raise PeerLost(f"process {p} sent {len(theirs)} items, not {len(rows)}")
        for k, item in zip(rows, theirs, strict=True):
            out[k] = item
    return out
