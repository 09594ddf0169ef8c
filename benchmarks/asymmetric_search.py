"""Are collisionless gaits symmetric?  A search of the three-link model for asymmetric
collisionless gaits with the whole-stride formulation (issue 13 item 6).

What is run
-----------
1. The symmetric three-link gaits used as seeds, by the symmetric solver: the
   continuous-contact gait (rates 9.74058, -7.12903, -28.9644 from `jaxbrach search`) and
   the published ricochet gait at 20 degrees with its family members at 10, 15, 25, 30
   degrees (natural-parameter steps from it).  For each: the whole-stride residual there
   and the singular values of the Jacobian's even (symmetric) and odd (symmetry-breaking)
   blocks (`whole_stride.symmetry_blocks`).
2. For each formulation -- continuous contact (overdetermined by one) and ricochet with a
   free release (square) -- `search_asymmetric`: half the guesses random (states on the
   section at random energies, durations read off the motion), half around the seeds
   (relative perturbations 1% to 30%), a batched damped Newton, the converged roots
   polished, deduplicated, tested for symmetry (the orbit through Fix(M)) and verified by
   the stride map with a located catch.

Prints a table per search (guesses, converged, distinct roots, symmetric, asymmetric,
verified) and writes everything to JSON.

Usage: python benchmarks/asymmetric_search.py [--guesses N] [--seed S] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import jaxbrach as jb
from jaxbrach.asymmetric import shooting as ws
from jaxbrach.asymmetric.search import search_asymmetric
from jaxbrach.gait.gaits import Gait

CONTINUOUS_GUESS = [9.74058, -7.12903, -28.9644]
RICOCHET_GUESS = [9.991543419533, 3.500844111575, -6.919968841782]
RELEASES_DEG = (20.0, 15.0, 10.0, 25.0, 30.0)
ENERGY = {"continuous": (-30.0, 10.0), "ricochet": (20.0, 60.0)}
COLUMNS = ("guesses", "converged", "distinct", "symmetric", "asymmetric", "verified")
MORE = ("multi_crossing", "catch_verified_multi_crossing", "degenerate")


def symmetric_seeds(model):
    """(continuous seeds, ricochet seeds, rows describing them)."""
    rows = []
    cont = ws.WholeStride(model, "continuous")
    sol = jb.solve(model, Gait("continuous"), CONTINUOUS_GUESS)
    t = float(sol.half.t_section)
    z_c = ws.from_symmetric(cont, np.asarray(sol.params), t, t)
    rows.append(_seed_row(cont, z_c, "continuous", None))
    ric = ws.WholeStride(model, "ricochet")
    z_r, guess = [], RICOCHET_GUESS
    for deg in RELEASES_DEG:
        if deg == 25.0:
            guess = RICOCHET_GUESS  # go up from 20 degrees again
        sol = jb.solve(model, Gait("ricochet"), guess, release_deg=deg)
        if not bool(sol.converged):
            continue
        p = np.asarray(sol.params)
        guess = p[: model.n]
        z = ws.from_symmetric(ric, guess, float(sol.half.t_release), float(sol.half.t_section))
        z_r.append(z)
        rows.append(_seed_row(ric, z, "ricochet", deg))
    return np.asarray([z_c]), np.asarray(z_r), rows


def _seed_row(problem, z, kind, deg):
    s = ws.summary(problem, z)
    blocks = ws.symmetry_blocks(problem, z)
    return {
        "kind": kind,
        "release_deg": deg,
        "rates": s["section_state"][problem.model.n :],
        "energy": s["energy"],
        "residual_max": s["residual_max"],
        "even_singular_values": blocks["even"].tolist(),
        "odd_singular_values": blocks["odd"].tolist(),
    }


def print_table(results):
    """The table of every search, then the multi-crossing and degenerate roots apart."""
    print(f"{'search':<36}" + "".join(f"{c:>11}" for c in COLUMNS))
    for name, out in results.items():
        print(f"{name:<36}" + "".join(f"{out['table'][c]:>11}" for c in COLUMNS))
    for name, out in results.items():
        print(f"{name}: " + ", ".join(f"{c} {out['table'][c]}" for c in MORE))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--guesses", type=int, default=300, help="guesses per search")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default="asymmetric_search.json")
    parser.add_argument("--kinds", default="continuous,ricochet", help="searches to run")
    args = parser.parse_args()
    jb.enable_compilation_cache()
    t0 = time.perf_counter()
    model = jb.get_model("three-link")
    seeds_c, seeds_r, seed_rows = symmetric_seeds(model)
    print("symmetric seeds (whole-stride residual, smallest even / odd singular value):")
    for r in seed_rows:
        print(
            f"  {r['kind']:<10} {str(r['release_deg']):>5}  E = {r['energy']:8.3f} J  "
            f"|r| = {r['residual_max']:.1e}  even {r['even_singular_values'][-1]:.2e}  "
            f"odd {r['odd_singular_values'][-1]:.2e}"
        )
    results = {}
    for kind, seeds in (("continuous", seeds_c), ("ricochet", seeds_r)):
        if kind not in args.kinds.split(","):
            continue
        problem = ws.WholeStride(model, kind)
        name = f"three-link {kind}" + (" (free release)" if kind == "ricochet" else "")
        out = search_asymmetric(
            problem, args.guesses, seed=args.seed, energy=ENERGY[kind], seeds=seeds
        )
        results[name] = out
        print(f"{name}: {out['table']}  codes {out['codes']}  {out['elapsed_s']:.0f} s", flush=True)
        _print_roots(out)
    print_table(results)
    doc = {
        "seeds": seed_rows,
        "searches": results,
        "elapsed_s": time.perf_counter() - t0,
        "max_symmetry_distance_of_symmetric_roots": {
            k: max([r["orbit_distance"] for r in v["roots"] if r["symmetric"]], default=None)
            for k, v in results.items()
        },
    }
    with open(args.json, "w") as f:
        json.dump(doc, f, indent=1)
    print(f"wrote {args.json} ({doc['elapsed_s']:.0f} s)")


def _print_roots(out):
    for r in out["roots"]:
        rel = f" θ_rel {r['release_deg']:7.3f}°" if "release_deg" in r else ""
        print(
            f"  E {r['energy']:8.3f} J  T {r['period']:.4f} s  L {r['stride_length']:.4f} m"
            f"{rel}  sym-dist {r['orbit_distance']:.1e}  sym {r['symmetric']}  "
            f"verified {r['verified']}  periodic {r['stride_map']['periodicity_error']:.1e}"
        )


if __name__ == "__main__":
    main()
