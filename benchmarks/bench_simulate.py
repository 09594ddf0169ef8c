"""Benchmark: `simulate --grid`'s two strategies, "map" (each grid point through the
one-stride program, the CPU default) and "vmap" (a batch in one vmapped program, the
accelerators' default), in one process, on the same grid.

For the two-link continuous gait (its published rates) and the five-link ricochet gait at
22.3 deg (solved here from its guess), a K x K grid of `--strides` strides, one batch of K^2
points (two-link: `energy=-1e-3:1e-3:K`, `rate=2:0:0.002:K`, bench_distributed.py's; the
unstable five-link gait falls from those at once, so 1e-7 and 2e-7 for it): `jb.simulate_grid`
with each strategy, the first call (for "vmap" its compile: the vmapped program is built
into a fresh cache folder; the one-stride program "map" uses is built before the timings,
by `jb.simulate` of the gait, as every `simulate` command's start check builds it) and the
median of --repeats warm calls.  Checked in the same run: both strategies give the same
outcome, strides survived and strides caught at every point; the largest difference of the
end energies is reported (the two programs round differently, within the integrator's
energy drift).

No scipy column: the plain scipy script (scipy_way.py) solves the shooting problem; it has
no stride map with catches to simulate.

Usage: python benchmarks/bench_simulate.py [--grid K] [--strides N] [--repeats R] [--json OUT]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "bench_simulate.json"
STRATEGIES = ("map", "vmap")


def gaits():
    """(name, solution or gait dict, perturbation size) of the two benchmarked gaits."""
    import jaxbrach as jb
    from jaxbrach.reproduce.published import published_rates

    two = {"model": "two-link", "gait": "continuous"}
    two["rates"] = list(published_rates("two-link", "continuous"))
    guess = [13.7, -2.48, 7.93, -1.70, -5.64]
    five = jb.solve(jb.five_link(), jb.Gait("ricochet"), guess, release_deg=22.3)
    return [("two-link continuous", two, 1e-3), ("five-link ricochet 22.3°", five, 1e-7)]


def as_input(gait, folder: str):
    """A solution file's path for a dict, else the Solution itself."""
    if not isinstance(gait, dict):
        return gait
    path = os.path.join(folder, f"{gait['model']}.json")
    with open(path, "w") as f:
        json.dump(gait, f)
    return path


def bench_gait(name, gait, size: float, k: int, strides: int, repeats: int, folder: str) -> dict:
    import jaxbrach as jb

    source = as_input(gait, folder)
    grid = [f"energy={-size:g}:{size:g}:{k}", f"rate=2:0:{2 * size:g}:{k}"]
    jb.simulate(source, strides=1)  # the one-stride program, as every start check builds it
    row: dict = {"gait": name, "points": k * k, "strides": strides, "grid": grid}
    docs = {}
    for strategy in STRATEGIES:
        print(f"[{name}] {strategy}: first call ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        docs[strategy] = jb.simulate_grid(source, grid, strides=strides, batch=k * k,
                                          strategy=strategy)  # fmt: skip
        first = time.perf_counter() - t
        warm = []
        for _ in range(repeats):
            t = time.perf_counter()
            jb.simulate_grid(source, grid, strides=strides, batch=k * k, strategy=strategy)
            warm.append(time.perf_counter() - t)
        w = statistics.median(warm)
        row[strategy] = {
            "first_s": first,
            "warm_s": w,
            "warm_s_all": warm,
            "ms_per_point": 1e3 * w / (k * k),
            "outcomes": docs[strategy]["outcomes"],
        }
    a, b = (docs[s]["map"] for s in STRATEGIES)
    keys = ("outcome", "strides_survived", "strides_caught")
    row["same_outcomes"] = all(ea[key] == eb[key] for ea, eb in zip(a, b) for key in keys)
    ends = [abs(ea["energy_end"] - eb["energy_end"]) for ea, eb in zip(a, b)]
    row["max_energy_end_diff"] = max(ends)
    row["vmap_over_map"] = row["vmap"]["warm_s"] / row["map"]["warm_s"]
    return row


def machine_info() -> dict:
    import jax
    import jaxlib

    return {
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "jax_devices": [str(d) for d in jax.devices()],
    }


def print_table(doc: dict) -> None:
    print(f"simulate --grid, one batch, {doc['strides']} strides; warm: median of {doc['repeats']}")
    print(f"{'gait':<26} {'points':>6} {'strategy':>8} {'first (s)':>10} {'warm (s)':>9} "
          f"{'ms/point':>9}  outcomes")  # fmt: skip
    for r in doc["rows"]:
        for s in STRATEGIES:
            x = r[s]
            print(f"{r['gait']:<26} {r['points']:>6} {s:>8} {x['first_s']:>10.2f} "
                  f"{x['warm_s']:>9.2f} {x['ms_per_point']:>9.1f}  {x['outcomes']}")  # fmt: skip
        print(
            f"{'':<26} vmap/map warm {r['vmap_over_map']:.2f}x; same outcomes: "
            f"{r['same_outcomes']}; max |energy_end difference| {r['max_energy_end_diff']:.1e} J"
        )


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", type=int, default=8, metavar="K", help="K x K points (default 8)")
    p.add_argument("--strides", type=int, default=3, help="strides per point (default 3)")
    p.add_argument("--repeats", type=int, default=2, help="warm calls timed (default 2)")
    p.add_argument("--json", default=str(DEFAULT_JSON), help="output JSON")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    folder = tempfile.mkdtemp(prefix="jaxbrach-bench-simulate-")
    os.environ["JAXBRACH_CACHE_DIR"] = os.path.join(folder, "cache")  # nothing stored before
    rows = [
        bench_gait(name, gait, size, args.grid, args.strides, args.repeats, folder)
        for name, gait, size in gaits()
    ]
    doc = {
        "benchmark": "bench_simulate",
        "date": datetime.date.today().isoformat(),
        "machine": machine_info(),
        "strides": args.strides,
        "repeats": args.repeats,
        "rows": rows,
    }
    print_table(doc)
    Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.json}", file=sys.stderr)
    return 0 if all(r["same_outcomes"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
