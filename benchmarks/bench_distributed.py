"""Benchmark: `jaxbrach search --distributed` on 2 local processes against 1 process.

What is measured
----------------
The whole command, `jaxbrach search two-link --gait continuous --grid N --energy 1,40
--workers 1 --no-figures --json` (the energy x phase grid of bench_search.py), in fresh
processes timed from outside (start-up, join, trace, compile, batch, gather, polish,
verification, output):

- 1 process x 1 worker: `python -m jaxbrach search ...`;
- 2 processes x 1 worker: `benchmarks/launch_local.py -n 2 -- search ...` (a free local
  port, one CPU device per process, gloo), so each process searches half the grid.

N = 2*10^4 and 10^5 (--sizes), each configuration `--repeats` times (default 1), the two
interleaved; medians reported.  Targets on a 2-core machine: >= 1.4x at 2*10^4 and
>= 1.6x at 10^5.  The results must be the same: the codes per result name, the converged
count and the distinct gaits (rates to 1e-10) of the two runs are compared.  JAX's
persistent compilation cache is off in every process (JAXBRACH_CACHE_DIR=off), so both
configurations trace and compile everything, as a first run does.

`--simulate`: the same for `jaxbrach simulate GAIT --grid energy=-1e-3:1e-3:K --grid
rate=2:0:0.002:K --strides 2 --json` (the two-link gait of docs/published-gaits.md, a K x K
grid, K = 6 by
default: `--simulate-grid K`): 1 process (one compiled batch of the next power of two >= K^2
points) against 2 (each process its half, in a batch of its own); the maps must be equal
(every point's outcome and numbers).  The CPU seconds of every process of a run (user +
system, summed) are reported too: each process traces and compiles the stride program
itself, so 2 processes spend that twice, and on a machine whose cores are busy with other
work the wall times say little.

Nothing else should run on the machine meanwhile (the timings are of whole cores).

Usage: python benchmarks/bench_distributed.py [--sizes 20000,100000] [--repeats 1]
       [--simulate [--simulate-grid 6]] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "bench_distributed.json"
SIZES = (20000, 100000)
ENERGY = (1.0, 40.0)  # mid-swing kinetic energy range of the grid (J), as bench_search.py
TARGETS = {20000: 1.4, 100000: 1.6}  # speed-up 2 processes / 1 process, whole command
SAME_RATES_ATOL = 1e-10
TWO_LINK = [1.5505189108055, 11.733043896405]  # docs/published-gaits.md, continuous, 1st crossing
SIM_STRIDES = 2


def search_args(n: int) -> list[str]:
    lo, hi = ENERGY
    out = ["search", "two-link", "--gait", "continuous", "--grid", str(n)]
    out += ["--energy", f"{lo},{hi}", "--workers", "1", "--no-figures", "--no-progress"]
    return out + ["--json"]


def bench_env() -> dict:
    env = dict(os.environ, JAXBRACH_CACHE_DIR="off")
    env.pop("XLA_FLAGS", None)  # one CPU device per process
    return env


def run_one(n: int) -> dict:
    """`jaxbrach search` in one fresh process, timed from outside."""
    print(f"[1 process] N = {n} ...", file=sys.stderr)
    cmd = [sys.executable, "-m", "jaxbrach", *search_args(n)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=bench_env())
    return _result(p.returncode, p.stdout, p.stderr, time.perf_counter() - t0)


def run_two(n: int) -> dict:
    """The same command on 2 fresh processes (`launch_local.py -n 2`), timed from outside."""
    print(f"[2 processes] N = {n} ...", file=sys.stderr)
    cmd = [sys.executable, str(HERE / "launch_local.py"), "-n", "2", "--", *search_args(n)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=bench_env())
    return _result(p.returncode, p.stdout, p.stderr, time.perf_counter() - t0)


def _result(rc: int, stdout: str, stderr: str, wall: float) -> dict:
    if rc not in (0, 1) or not stdout.strip():
        return {"wall_s": wall, "rc": rc, "error": stderr[-2000:]}
    doc = json.loads(stdout)
    keep = ("n_guesses", "n_converged", "n_distinct", "elapsed_s", "compile_s", "devices")
    out = {k: doc[k] for k in keep}
    out.update(
        wall_s=wall,
        rc=rc,
        processes=doc.get("processes", 1),
        codes=doc["codes"],
        rates=[s["rates"] for s in doc["solutions"]],
        stderr_lines=[ln for ln in stderr.splitlines() if ln.strip()],
    )
    return out


def same_results(a: dict, b: dict) -> dict:
    """Do two runs agree: codes per name, converged count, distinct gaits' rates?"""
    ra, rb = a.get("rates"), b.get("rates")
    same_rates = (
        ra is not None
        and rb is not None
        and len(ra) == len(rb)
        and all(
            len(x) == len(y) and all(abs(u - v) <= SAME_RATES_ATOL for u, v in zip(x, y))
            for x, y in zip(ra, rb)
        )
    )
    return {
        "same_codes": a.get("codes") == b.get("codes"),
        "same_converged": a.get("n_converged") == b.get("n_converged"),
        "same_gaits": bool(same_rates),
    }


def _first_error(row: dict, runs: dict) -> bool:
    """Record the first failed run's error in `row`; whether there was one."""
    bad = [r for rs in runs.values() for r in rs if "error" in r]
    if bad:
        row["error"] = bad[0]["error"]
    return bool(bad)


def _medians(row: dict, runs: dict, fields: dict) -> None:
    """row[f"{key}_{name}"] = the median of each run's `fields[name]`, per key of `runs`."""
    for key, rs in runs.items():
        for name, field in fields.items():
            row[f"{key}_{name}"] = statistics.median(r[field] for r in rs)


def bench_size(n: int, repeats: int) -> dict:
    runs: dict[str, list[dict]] = {"one": [], "two": []}
    for _ in range(repeats):  # interleaved: drifts of the machine hit both alike
        runs["one"].append(run_one(n))
        runs["two"].append(run_two(n))
    row: dict = {"n": n, "repeats": repeats, "runs": runs}
    if _first_error(row, runs):
        return row
    _medians(row, runs, {"wall_s": "wall_s", "search_s": "elapsed_s"})
    row["speedup"] = row["one_wall_s"] / row["two_wall_s"]
    row["search_speedup"] = row["one_search_s"] / row["two_search_s"]
    row["target"] = TARGETS.get(n)
    checks = [same_results(runs["one"][0], r) for r in runs["one"][1:] + runs["two"]]
    row["same"] = {k: all(c[k] for c in checks) for k in checks[0]}
    row["n_distinct"] = runs["one"][0]["n_distinct"]
    row["two_devices"] = runs["two"][0]["devices"]
    row["two_processes"] = runs["two"][0]["processes"]
    return row


def print_table(rows: list[dict]) -> None:
    print()
    print("two-link search, whole command, fresh processes (1 worker each, cache off)")
    head = (
        f"{'N':>8} {'1 proc (s)':>11} {'2 procs (s)':>12} {'speed-up':>9} {'target':>7} "
        f"{'search 1/2 (s)':>15} {'distinct':>9} {'same':>5}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        if "error" in r:
            print(f"{r['n']:>8} error: {r['error'].strip().splitlines()[-1][:80]}")
            continue
        target = f"{r['target']:.1f}x" if r["target"] else "-"
        ok = "yes" if all(r["same"].values()) else "NO"
        search = f"{r['one_search_s']:.1f}/{r['two_search_s']:.1f}"
        print(
            f"{r['n']:>8} {r['one_wall_s']:>11.1f} {r['two_wall_s']:>12.1f} "
            f"{r['speedup']:>8.2f}x {target:>7} {search:>15} {r['n_distinct']:>9} {ok:>5}"
        )
    print()


def simulate_args(gait: str, k: int) -> list[str]:
    out = ["simulate", gait, "--grid", f"energy=-1e-3:1e-3:{k}", "--grid", f"rate=2:0:0.002:{k}"]
    return out + ["--strides", str(SIM_STRIDES), "--no-progress", "--json"]


def _cpu_children() -> float:
    """CPU seconds (user + system) of the finished child processes and theirs."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _simulate_run(cmd: list[str]) -> dict:
    t0, cpu0 = time.perf_counter(), _cpu_children()
    p = subprocess.run(cmd, capture_output=True, text=True, env=bench_env())
    wall, cpu = time.perf_counter() - t0, _cpu_children() - cpu0
    if p.returncode not in (0, 1) or not p.stdout.strip():
        return {"wall_s": wall, "rc": p.returncode, "error": p.stderr[-2000:]}
    doc = json.loads(p.stdout)
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "rc": p.returncode,
        "processes": doc.get("processes", 1),
        "outcomes": doc["outcomes"],
        "map": doc["map"],
        "stderr_lines": [ln for ln in p.stderr.splitlines() if ln.strip()],
    }


def bench_simulate(k: int, repeats: int) -> dict:
    """`simulate --grid` (k x k two-link points) on 1 and on 2 fresh processes."""
    with tempfile.TemporaryDirectory() as tmp:
        gait = str(Path(tmp) / "two-link.json")
        doc = {"model": "two-link", "gait": "continuous", "rates": TWO_LINK}
        Path(gait).write_text(json.dumps(doc))
        argv = simulate_args(gait, k)
        one_cmd = [sys.executable, "-m", "jaxbrach", *argv]
        two_cmd = [sys.executable, str(HERE / "launch_local.py"), "-n", "2", "--", *argv]
        runs: dict[str, list[dict]] = {"one": [], "two": []}
        for _ in range(repeats):
            print(f"[1 process] simulate grid {k}x{k} ...", file=sys.stderr)
            runs["one"].append(_simulate_run(one_cmd))
            print(f"[2 processes] simulate grid {k}x{k} ...", file=sys.stderr)
            runs["two"].append(_simulate_run(two_cmd))
    row: dict = {"grid": f"{k}x{k}", "points": k * k, "strides": SIM_STRIDES, "runs": runs}
    if _first_error(row, runs):
        return row
    _medians(row, runs, {"wall_s": "wall_s", "cpu_s": "cpu_s"})
    row["speedup"] = row["one_wall_s"] / row["two_wall_s"]
    ref = runs["one"][0]["map"]
    row["same_map"] = all(r["map"] == ref for r in runs["one"][1:] + runs["two"])
    row["outcomes"] = runs["one"][0]["outcomes"]
    for rs in runs.values():
        for r in rs:
            del r["map"]  # (the JSON keeps the timings and outcomes)
    return row


def print_simulate_table(row: dict) -> None:
    print(f"two-link simulate --grid, {row['strides']} strides, whole command, fresh processes")
    head = (
        f"{'grid':>7} {'1 proc (s)':>11} {'2 procs (s)':>12} {'speed-up':>9} "
        f"{'CPU 1/2 (s)':>12} {'same map':>9}"
    )
    print(head)
    print("-" * len(head))
    if "error" in row:
        print(f"{row['grid']:>7} error: {row['error'].strip().splitlines()[-1][:80]}")
    else:
        same = "yes" if row["same_map"] else "NO"
        cpu = f"{row['one_cpu_s']:.0f}/{row['two_cpu_s']:.0f}"
        print(
            f"{row['grid']:>7} {row['one_wall_s']:>11.1f} {row['two_wall_s']:>12.1f} "
            f"{row['speedup']:>8.2f}x {cpu:>12} {same:>9}"
        )
    print()


def machine_info() -> dict:
    import jax

    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "jax": jax.__version__,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--sizes",
        default=",".join(map(str, SIZES)),
        help="grid sizes N, comma-separated (default %(default)s)",
    )
    p.add_argument("--repeats", type=int, default=1, help="runs per configuration (default 1)")
    p.add_argument(
        "--simulate",
        action="store_true",
        help="time `simulate --grid` (1 vs 2 processes) instead of the search",
    )
    p.add_argument(
        "--simulate-grid", type=int, default=6, metavar="K", help="K x K points (default 6)"
    )
    p.add_argument("--json", help="output JSON (default: bench_distributed[_simulate].json)")
    return p.parse_args(argv)


def main_simulate(args) -> int:
    if args.simulate_grid < 1 or args.repeats < 1:
        raise SystemExit("bench_distributed: give --simulate-grid K >= 1 and --repeats >= 1")
    t0 = time.perf_counter()
    row = bench_simulate(args.simulate_grid, args.repeats)
    print()
    print_simulate_table(row)
    rep = {
        "benchmark": "bench_distributed --simulate",
        "machine": machine_info(),
        "launcher": "benchmarks/launch_local.py -n 2",
        "rows": [row],
        "total_s": time.perf_counter() - t0,
    }
    out = args.json or str(HERE / "bench_distributed_simulate.json")
    Path(out).write_text(json.dumps(rep, indent=2) + "\n")
    print(f"wrote {out}")
    return 1 if "error" in row or not row["same_map"] else 0


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.simulate:
        return main_simulate(args)
    args.json = args.json or str(DEFAULT_JSON)
    sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
    if not sizes or min(sizes) < 2 or args.repeats < 1:
        raise SystemExit("bench_distributed: give --sizes N,... (each >= 2) and --repeats >= 1")
    t0 = time.perf_counter()
    rows = [bench_size(n, args.repeats) for n in sizes]
    print_table(rows)
    rep = {
        "benchmark": "bench_distributed",
        "machine": machine_info(),
        "launcher": "benchmarks/launch_local.py -n 2",
        "rows": rows,
        "total_s": time.perf_counter() - t0,
    }
    Path(args.json).write_text(json.dumps(rep, indent=2) + "\n")
    print(f"wrote {args.json}")
    failed = any("error" in r or not all(r["same"].values()) for r in rows)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
