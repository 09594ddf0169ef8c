"""The two-link parameter study (issue 13 item 5): which arm masses and arm COM positions
admit gibbon-like gaits.  Follows the default two-link seeds (`TWO_LINK_SEEDS`: the
published continuous gait of Fig. 6, the second continuous gait, the 20 deg ricochet gait)
over a grid of arm.mass x arm.com, prints a table per seed, writes the JSON and the figure.

    python benchmarks/study.py --n 12 --json study.json --out docs/study.png

Timings are of this process: the first run compiles the row programs (one per gait kind),
--repeat 2 times a warm run too (the same --n: nothing compiles again).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _table(study) -> str:
    """One block per seed: rows of the grid (second axis, top = largest), a letter per
    point: G gibbon-like, n gait but not gibbon-like, . no gait found."""
    xs, ys = study.values
    lines = []
    for s, seed in enumerate(study.seeds):
        lines.append(f"{seed['label']}  (columns {study.names[0]} {xs[0]:.3g}..{xs[-1]:.3g})")
        for i in range(len(ys) - 1, -1, -1):
            marks = "".join(
                "." if not study.found[s, i, j] else ("G" if study.gibbon_like[s, i, j] else "n")
                for j in range(len(xs))
            )
            lines.append(f"  {study.names[1]} {ys[i]:.4f}  {marks}")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Run the study; print the tables and timings; write --json and --out."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=12, help="points per axis")
    ap.add_argument("--mass", default="0.3:2.0", help="arm.mass range, x the published value")
    ap.add_argument("--com", default="0.2:0.8", help="arm.com range, x arm.length")
    ap.add_argument("--repeat", type=int, default=1, help="run it this many times (timings)")
    ap.add_argument("--json", help="write the study's to_dict() here")
    ap.add_argument("--out", help="write the figure here (PNG)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import jaxbrach as jb
    from jaxbrach.continuation.study import parameter_study, row_compiles
    from jaxbrach.continuation.study_result import OUTCOMES
    from jaxbrach.viz.study import plot_study

    model = jb.get_model("two-link")
    m0, length = float(model.params["arm.mass"]), float(model.params["arm.length"])
    lo, hi = (float(v) for v in args.mass.split(":"))
    clo, chi = (float(v) for v in args.com.split(":"))
    axes = {
        "arm.mass": m0 * np.linspace(lo, hi, args.n),
        "arm.com": length * np.linspace(clo, chi, args.n),
    }
    t_import = time.perf_counter() - t0
    for k in range(args.repeat):
        t1 = time.perf_counter()
        study = parameter_study(model, None, axes)
        t2 = time.perf_counter()
        print(f"run {k + 1}: {t2 - t1:.1f} s, {row_compiles()} row programs compiled so far")
    print(_table(study))
    counts = {o: int(np.sum(study.outcome == k)) for k, o in enumerate(OUTCOMES)}
    print(f"best gait per point: {counts}")
    print(f"study {t2 - t1:.1f} s (solve {study.seconds['solve']:.1f} s, judge "
          f"{study.seconds['judge']:.1f} s), {study.row_calls} row calls, {row_compiles()} "
          f"row programs compiled; imports {t_import:.1f} s")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(study.to_dict(), f, indent=1)
    if args.out:
        print("figure:", plot_study(study, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
