"""Benchmark: continuation of a gait family and homotopy between models.

What is measured
----------------
1. The three-link ricochet family in the release angle, 20 -> 25 degrees, from the
   published gait:

   * jaxbrach: `jaxbrach.continue_gait` (pseudo-arclength, one compiled corrector: Newton
     on the conditions plus the arclength equation, the tangent from the same Jacobian).
     The first run traces and compiles; the second is timed warm.  Reported: corrector
     calls, time per call after compile, and the XLA compiles counted in each run
     (`jax_log_compiles`): the warm run must compile nothing.
   * the scipy way: natural-parameter continuation over the same release angles as the
     points jaxbrach placed, `scipy.optimize.root(hybr)` from the previous root at each,
     on the numpy shooting of bench_solve.py (solve_ivp DOP853 with events, rtol = atol
     = 1e-12).  Reported: time per step, and the ratio.
2. Whole commands in fresh processes (cold compilation cache, then warm; skip with
   --skip-cli): `jaxbrach homotopy` three-link (20 degrees) -> five-link, and two-link
   (a ricochet gait at 20 degrees) -> three-link.

Usage: python benchmarks/bench_continue.py [--json OUT] [--skip-cli]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import root

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_solve import (  # noqa: E402
    XTOL,
    NumpyChain,
    integrate_to_event,
    machine_info,
    terminal_event,
    wrap,
)

DEFAULT_JSON = HERE / "bench_continue.json"
THREE = (9.991543419533, 3.500844111575, -6.919968841782)
TARGET_MS_PER_STEP = 20.0  # the goal for the three-link family on this machine


def three_link_residual(chain: NumpyChain, rates, theta_rel: float):
    """Three-link ricochet in plain numpy: [th1 + th2 - pi, thd1 - thd2, th3] at the apex."""
    n = chain.n
    y0 = np.concatenate([np.zeros(n), rates])
    rel = integrate_to_event(
        chain.pinned_field(), y0, 0.0, terminal_event(lambda y: y[0] - theta_rel, +1)
    )
    if rel is None:
        return np.full(3, 1e3)
    apex = integrate_to_event(
        chain.free_field(), chain.release(rel[1]), rel[0], terminal_event(lambda y: y[n + 3], -1)
    )
    if apex is None:
        return np.full(3, 1e3)
    th, thd = apex[1][2 : n + 2], apex[1][n + 4 :]
    return np.array([wrap(th[0] + th[1] - np.pi), thd[0] - thd[1], wrap(th[2])])


class _CompileCounter(logging.Handler):
    def __init__(self):
        super().__init__()
        self.n = 0

    def emit(self, record):
        if "Finished XLA compilation" in record.getMessage():
            self.n += 1


def bench_family() -> dict:
    import jax

    import jaxbrach as jb
    from jaxbrach.continuation import branch

    counter = _CompileCounter()
    logging.getLogger("jax").addHandler(counter)
    jax.config.update("jax_log_compiles", True)
    calls = {"n": 0}
    original = branch.correct

    def counted(*a, **k):
        calls["n"] += 1
        return original(*a, **k)

    branch.correct = counted
    model = jb.three_link()
    sol = jb.solve(model, "ricochet", THREE, release_deg=20.0)
    runs = []
    for _ in range(2):
        calls["n"], counter.n = 0, 0
        t0 = time.perf_counter()
        fam = jb.continue_gait(model, jb.Gait("ricochet"), sol.params, "release", 25.0)
        runs.append((time.perf_counter() - t0, calls["n"], counter.n, fam))
    branch.correct = original
    jax.config.update("jax_log_compiles", False)
    (cold_s, _, cold_compiles, _), (warm_s, warm_calls, warm_compiles, fam) = runs
    pts = fam.branch.points
    return {
        "ended": fam.branch.ended,
        "points": len(pts),
        "corrector_calls": warm_calls,
        "first_run_s": cold_s,
        "warm_run_s": warm_s,
        "ms_per_call": 1e3 * warm_s / warm_calls,
        "xla_compiles_first_run": cold_compiles,
        "xla_compiles_warm_run": warm_compiles,
        "release_deg": [math.degrees(p.param) for p in pts],
        "final_rates": [float(v) for v in fam.branch.final.point[:3]],
        "_model": model,
    }


def bench_scipy_family(model, releases_deg) -> dict:
    chain = NumpyChain.from_model(model)
    x = np.asarray(THREE)
    steps = []
    t0 = time.perf_counter()
    for deg in releases_deg:
        sol = root(lambda r, d=deg: three_link_residual(chain, r, math.radians(d)), x,
                   method="hybr", options={"xtol": XTOL})  # fmt: skip
        steps.append(bool(sol.success))
        x = sol.x
    elapsed = time.perf_counter() - t0
    return {
        "steps": len(steps),
        "converged": sum(steps),
        "seconds": elapsed,
        "ms_per_step": 1e3 * elapsed / len(steps),
        "final_rates": x.tolist(),
    }


def bench_cli(workdir: Path) -> dict:
    exe = [sys.executable, "-m", "jaxbrach.cli.main"]
    out = {}
    env = dict(os.environ, JAXBRACH_CACHE_DIR=str(workdir / "cache"))
    three = workdir / "three.json"
    two = workdir / "two.json"
    subprocess.run([*exe, "solve", "three-link", "--gait", "ricochet", "--release", "20",
                    "--guess", ",".join(map(str, THREE)), "--save", str(three), "--json"],
                   env=env, check=True, capture_output=True)  # fmt: skip
    subprocess.run([*exe, "solve", "two-link", "--gait", "ricochet", "--release", "20",
                    "--guess", "7.7,7.5", "--save", str(two), "--json"],
                   env=env, check=True, capture_output=True)  # fmt: skip
    for name, src, to in (("three->five", three, "five-link"), ("two->three", two, "three-link")):
        for cache in ("cold", "warm"):
            e = dict(env, JAXBRACH_CACHE_DIR=str(workdir / f"cache-{name}"))
            t0 = time.perf_counter()
            p = subprocess.run([*exe, "homotopy", str(src), "--to", to, "--json", "--no-progress"],
                               env=e, capture_output=True, text=True)  # fmt: skip
            doc = json.loads(p.stdout) if p.stdout.strip() else {}
            out[f"{name} {cache}"] = {
                "seconds": time.perf_counter() - t0,
                "rc": p.returncode,
                "final_rates": (doc.get("final") or {}).get("rates"),
                "points": len(doc.get("steps", [])),
            }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(DEFAULT_JSON), help="write results here")
    ap.add_argument("--skip-cli", action="store_true", help="skip the whole-command timings")
    args = ap.parse_args(argv)
    fam = bench_family()
    model = fam.pop("_model")
    sp = bench_scipy_family(model, fam["release_deg"][1:])
    ratio = sp["ms_per_step"] / fam["ms_per_call"]
    print("three-link ricochet family, release 20 -> 25 deg")
    print(f"{'':28s}{'jaxbrach':>14s}{'scipy':>14s}")
    print(f"{'steps (corrector calls)':28s}{fam['corrector_calls']:>14d}{sp['steps']:>14d}")
    print(f"{'ms per step after compile':28s}{fam['ms_per_call']:>14.1f}{sp['ms_per_step']:>14.1f}")
    print(f"{'first run incl. compile (s)':28s}{fam['first_run_s']:>14.1f}")
    print(f"{'XLA compiles: first / warm':28s}{fam['xla_compiles_first_run']:>9d} / "
          f"{fam['xla_compiles_warm_run']}")  # fmt: skip
    print(f"scipy / jaxbrach per step: {ratio:.1f}x  (goal: <= {TARGET_MS_PER_STEP} ms per step)")
    gap = np.max(np.abs(np.asarray(fam["final_rates"]) - np.asarray(sp["final_rates"])))
    print(f"final rates differ by {gap:.1e} (scipy root xtol {XTOL:g})")
    result = {"machine": machine_info(), "family": fam, "scipy_family": sp, "ratio": ratio}
    if not args.skip_cli:
        with tempfile.TemporaryDirectory() as d:
            result["cli"] = bench_cli(Path(d))
        for k, v in result["cli"].items():
            print(f"jaxbrach homotopy {k:18s} {v['seconds']:7.1f} s  rc {v['rc']}  "
                  f"{v['points']} points")  # fmt: skip
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
