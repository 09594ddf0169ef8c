"""One process of a small distributed two-link search through the library API, for
test_distributed.py (not a test itself):

    python tests/distributed_job.py COORDINATOR NUM_PROCESSES PROCESS_ID GRID CHUNK OUT.npz

Process 0 writes the per-guess batch results and the gaits' rates to OUT.npz."""

from __future__ import annotations

import sys

import numpy as np


def main(argv: list[str]) -> int:
    coordinator, n, pid, grid, chunk, out = argv
    from jaxbrach.distributed.cluster import join, resolve_cluster

    cluster = join(resolve_cluster(coordinator, int(n), int(pid), timeout_s=60))  # first
    from jaxbrach.gait.gaits import Gait
    from jaxbrach.model.builders import get_model
    from jaxbrach.searcher import SearchSettings, energy_phase_grid
    from jaxbrach.searcher.distributed import distributed_search

    model = get_model("two-link")
    guesses, _, _ = energy_phase_grid(model, int(grid), (0.5, 30.0))
    settings = SearchSettings(chunk=int(chunk), workers=1)
    with cluster.session():
        res = distributed_search(cluster, model, Gait("continuous"), guesses, settings=settings)
    if cluster.is_main:
        b = res.batch
        rates = np.array([s["rates"] for s in res.solutions])
        np.savez(
            out,
            code=b.code,
            params=b.params,
            residual=b.residual,
            labels=res.labels,
            rates=rates,
            devices=b.devices,
        )
    else:
        print(res.line(), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
