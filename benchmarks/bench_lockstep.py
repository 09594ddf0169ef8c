"""Benchmark: the lock-step waste of the search's "vmap" strategy (issue 29, item 6).

Under `vmap` every lane of a chunk runs as long as the slowest lane: the Newton loop runs
until the last guess of the chunk stops, and every integration inside it until the
longest lane reaches its event.  The "map" strategy (`lax.map`, the CPU default) runs each
guess on its own.  This script runs one two-link continuous search grid (`jaxbrach search
two-link --grid N --energy 1,50`'s guesses) with "map" and with "vmap" at several chunk
sizes, each timed warm (its program compiled by an untimed first call), and reports:

* the time per guess of each, and vmap's ratio to map;
* the Newton lock-step waste at each chunk size, from map's own per-guess Newton steps:
  sum over chunks of chunk x (the chunk's most steps) over the sum of all steps (1 = none
  wasted), with the mean and the most steps of a chunk;
* whether vmap gives map's codes (and its roots to the search's batch tolerance).

The integrator's steps per lane are not reported: a batch result does not carry them, so
the waste inside each integration (the longest lane's steps against the mean) is not
measured here; the Newton factor is a lower bound of the whole waste.

Usage: python benchmarks/bench_lockstep.py [--n 1024] [--chunks 256,64,16] [--json OUT]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "bench_lockstep.json"
ENERGY = (1.0, 50.0)  # the issue's `--energy 1,50`


def newton_waste(steps: np.ndarray, chunk: int) -> dict:
    """Lock-step Newton waste of `steps` (per guess, in grid order) cut into chunks of
    `chunk`: lanes x the chunk's most steps, over the steps each lane needed."""
    chunks = [steps[i : i + chunk] for i in range(0, len(steps), chunk)]
    paid = sum(chunk * int(np.max(c)) for c in chunks)  # a short last chunk is padded
    return {
        "chunk": chunk,
        "newton_waste": paid / max(int(np.sum(steps)), 1),
        "mean_steps": float(np.mean([np.mean(c) for c in chunks])),
        "max_steps": float(np.mean([np.max(c) for c in chunks])),
    }


def timed(model, gait, guesses, settings):
    """(result of a warm call, its seconds): an untimed first call compiles."""
    from jaxbrach.searcher.batch import batch_newton

    batch_newton(model, gait, guesses[: settings.chunk], settings=settings)
    t0 = time.perf_counter()
    out = batch_newton(model, gait, guesses, settings=settings)
    return out, time.perf_counter() - t0


def run(n: int, chunks: list[int]) -> dict:
    import jaxbrach as jb
    from jaxbrach.searcher.batch import CONVERGED, DEDUP_BATCH_TOL

    model, gait = jb.two_link(), jb.Gait("continuous")
    guesses, _, _ = jb.energy_phase_grid(model, n, ENERGY)
    print(f"[map] {n} guesses ...", file=sys.stderr, flush=True)
    ref, map_s = timed(model, gait, guesses, jb.SearchSettings(strategy="map"))
    steps = np.asarray(ref.steps)
    ok = np.asarray(ref.code) == CONVERGED
    rows = []
    for chunk in chunks:
        print(f"[vmap] chunk {chunk} ...", file=sys.stderr, flush=True)
        settings = jb.SearchSettings(strategy="vmap", chunk=chunk)
        out, vmap_s = timed(model, gait, guesses, settings)
        same_codes = bool(np.array_equal(np.asarray(out.code), np.asarray(ref.code)))
        gap = float(np.max(np.abs(np.asarray(out.params)[ok] - np.asarray(ref.params)[ok])))
        rows.append(
            {
                **newton_waste(steps, chunk),
                "vmap_ms_per_guess": 1e3 * vmap_s / n,
                "vmap_over_map": vmap_s / map_s,
                "same_codes": same_codes,
                "max_root_gap": gap,
                "roots_within_batch_tol": gap <= DEDUP_BATCH_TOL,
            }
        )
    return {
        "n": n,
        "energy": list(ENERGY),
        "converged": int(np.sum(ok)),
        "map_ms_per_guess": 1e3 * map_s / n,
        "map_chunk": jb.SearchSettings().chunk,
        "mean_newton_steps": float(np.mean(steps)),
        "rows": rows,
    }


def print_table(rep: dict) -> None:
    print(
        f"two-link continuous, {rep['n']} guesses (energy {rep['energy'][0]:g}-"
        f"{rep['energy'][1]:g} J), {rep['converged']} converged; map: "
        f"{rep['map_ms_per_guess']:.2f} ms/guess, {rep['mean_newton_steps']:.2f} Newton steps"
        " a guess"
    )
    print()
    print(
        "| vmap chunk | ms/guess | vmap / map | Newton waste | mean steps | most steps "
        "| same codes | max root gap |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rep["rows"]:
        print(
            f"| {r['chunk']} | {r['vmap_ms_per_guess']:.2f} | {r['vmap_over_map']:.1f} | "
            f"{r['newton_waste']:.2f} | {r['mean_steps']:.2f} | {r['max_steps']:.2f} | "
            f"{'yes' if r['same_codes'] else 'NO'} | {r['max_root_gap']:.1e} |"
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1024, help="guesses (default %(default)s)")
    p.add_argument("--chunks", default="256,64,16", help="vmap chunk sizes (default %(default)s)")
    p.add_argument("--json", default=str(DEFAULT_JSON), help="output JSON (default: %(default)s)")
    args = p.parse_args(argv)
    chunks = [int(c) for c in args.chunks.split(",") if c]
    if args.n < 1 or not chunks or min(chunks) < 1:
        p.error("--n and every --chunks entry must be positive integers")
    rep = run(args.n, chunks)
    import jax

    rep["machine"] = {
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "device": str(jax.devices()[0].device_kind),
    }
    rep["date"] = datetime.date.today().isoformat()
    print_table(rep)
    Path(args.json).write_text(json.dumps(rep, indent=1, allow_nan=False) + "\n")
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0 if all(r["same_codes"] for r in rep["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())
