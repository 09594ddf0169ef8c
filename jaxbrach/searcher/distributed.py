"""A search over several processes or hosts (JAX's multi-controller runtime, `jax.distributed`).

Every process builds the same guesses and searches its own share of them on its local
devices, with the usual chunks, sharding and worker threads (`batch_newton`): process p of
P takes rows p, p + P, p + 2P, ... (interleaved, so that the shares cost alike: neighbouring
guesses of a grid cost alike, far ones do not).  The others hand their per-guess results
(every `BatchResult` field) to process 0 through the runtime's key-value store
(`distributed.cluster`); process 0 puts them back in guess order and runs the search's second
half (`finish_search`: deduplication, polish, verification, classification) on the whole
batch, as one process would.  Every guess is searched by the same program whatever its
process (rows never interact), so the per-guess codes and roots, and so the gaits, are
those of a one-process search on the same local devices.

    cluster = join(resolve_cluster("10.0.0.1:4321", 2, process_id))   # first thing
    with cluster.session():
        res = distributed_search(cluster, model, gait, guesses)
    # process 0: a SearchResult; the others: a ShareReport (what they searched)

Liveness and failures: `distributed.cluster` (a process that dies or falls silent stops the
others within the timeout, with one line).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import threading
import time
from collections.abc import Callable

import numpy as np

from ..distributed.cluster import Cluster, PeerLost, share
from ..gait.gaits import Gait
from ..model.chain import Chain
from .batch import BatchResult, batch_newton
from .progress import FIELDS
from .run import SearchResult, finish_search, warm_verification
from .settings import SearchSettings


@dataclasses.dataclass
class ShareReport:
    """What a process other than 0 searched: its rows, converged count, time, devices."""

    process_id: int
    num_processes: int
    n_guesses: int
    n_converged: int
    elapsed_s: float
    devices: int
    workers: int

    def line(self) -> str:
        return (
            f"jaxbrach: process {self.process_id} of {self.num_processes}: searched "
            f"{self.n_guesses} guesses ({self.n_converged} converged) in "
            f"{self.elapsed_s:.1f} s on {self.devices} device(s) x {self.workers} "
            "worker(s); results sent to process 0"
        )


def search_digest(model: Chain, gait: Gait, guesses, release_deg, settings) -> str:
    """A digest of what decides every guess's result (not of how the work is laid out:
    chunk, workers and devices may differ from process to process)."""
    h = hashlib.sha256()
    what = {
        "model": model.name,
        "parameters": model.parameters(),
        "gait": [gait.kind, gait.crossing, gait.ricochet],
        "release_deg": release_deg,
        "settings": [
            repr(settings.newton),
            repr(settings.integrator),
            repr(settings.loose_tol),
            settings.strategy,
            settings.batch_size,
        ],
    }
    h.update(json.dumps(what, sort_keys=True, default=repr).encode())
    h.update(np.ascontiguousarray(guesses, float).tobytes())
    return h.hexdigest()


def distributed_search(
    cluster: Cluster,
    model: Chain,
    gait: Gait,
    guesses,
    *,
    release_deg: float | None = None,
    settings: SearchSettings = SearchSettings(),
    progress: Callable | None = None,
    dedup_tol: float = 1e-6,
    max_distinct: int = 200,
) -> SearchResult | ShareReport:
    """`search` over the processes of `cluster` (every process calls it with the same
    arguments, `progress` aside): process 0 returns the SearchResult of the whole grid
    (`batch.devices`: the devices of every process), the others a ShareReport.  PeerLost
    when a process dies, falls silent or fails; ClusterError when the processes were
    given different searches."""
    t0 = time.perf_counter()
    model = model.with_known_compliance()  # as `search`: one elbow form compiled
    guesses = np.asarray(guesses, float)
    cluster.agree(search_digest(model, gait, guesses, release_deg, settings))
    rows = share(len(guesses), cluster.process_id, cluster.num_processes)
    warm = None
    if cluster.is_main:  # only process 0 verifies: trace its programs while XLA compiles
        warm = threading.Thread(
            target=warm_verification, args=(model, gait, guesses, release_deg), daemon=True
        )
    try:
        mine = batch_newton(
            model,
            gait,
            guesses[rows],
            release_deg=release_deg,
            settings=settings,
            progress=progress,
            on_traced=None if warm is None else warm.start,
            on_chunk=lambda i, results: cluster.check(),
        )
    finally:
        if warm is not None and warm.ident is not None:
            warm.join()
    meta = {
        "compile_s": mine.compile_s,
        "elapsed_s": mine.elapsed_s,
        "devices": mine.devices,
        "workers": mine.workers,
        "strategy": mine.strategy,
    }
    if not cluster.is_main:
        cluster.send({k: getattr(mine, k) for k in FIELDS}, dict(meta, rows=len(rows)))
        return ShareReport(
            cluster.process_id,
            cluster.num_processes,
            len(rows),
            int(np.sum(mine.converged)),
            time.perf_counter() - t0,
            mine.devices,
            mine.workers,
        )
    batch = _whole_batch(cluster, guesses, mine, meta, t0)
    return finish_search(
        model,
        gait,
        guesses,
        batch,
        release_deg=release_deg,
        settings=settings,
        dedup_tol=dedup_tol,
        max_distinct=max_distinct,
        t0=t0,
    )


def _whole_batch(cluster: Cluster, guesses, mine: BatchResult, meta: dict, t0) -> BatchResult:
    """Process 0: every process's rows (its own and the gathered ones) in guess order."""
    parts = {0: ({k: getattr(mine, k) for k in FIELDS}, dict(meta, rows=len(mine.code)))}
    parts.update(cluster.gather())
    n, devices = len(guesses), 0
    fields = {}
    for p, (arrays, header) in sorted(parts.items()):
        rows = share(n, p, cluster.num_processes)
        if any(len(arrays[k]) != len(rows) for k in FIELDS):
            raise PeerLost(f"process {p} sent {len(arrays['code'])} rows, not {len(rows)}")
        for k in FIELDS:
            if k not in fields:
                fields[k] = np.empty((n, *arrays[k].shape[1:]), arrays[k].dtype)
            fields[k][rows] = arrays[k]
        devices += int(header["devices"])
    return BatchResult(
        **fields,
        devices=devices,
        strategy=mine.strategy,
        compile_s=mine.compile_s,
        elapsed_s=time.perf_counter() - t0,
        workers=mine.workers,
    )
