"""`jaxbrach homotopy`: carry a gait to a richer model."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    NO_RESUME,
    BadInput,
    check_release_flag,
    emit,
    emit_interrupted,
    status_line,
)
from .continuation import load_start
from .progress import homotopy_bar


def _solve_style(model, gait, point, strides):
    """The solve-style object of a target-model gait, verified (by a fresh solve)."""
    from ..judge.report import solution_report
    from ..solver.solve import solve_point

    return solution_report(model, gait, solve_point(model, gait, point), strides)


def _doc(h, strides) -> dict:
    from ..continuation.family import family_dict

    legs = [{"name": leg.name, **family_dict(leg.family, None, None)} for leg in h.legs]
    steps, folds, bps = [], [], []
    for leg in legs:
        steps += [{"leg": leg["name"], **p} for p in leg["branch"]]
        folds += [{"leg": leg["name"], **p} for p in leg["folds"]]
        bps += [{"leg": leg["name"], **p} for p in leg["branch_points"]]
    final = None if h.final is None else _solve_style(*h.final, strides)
    alts = [_solve_style(*a, strides) for a in h.alternatives]
    return {
        "source": h.source,
        "model": h.target,
        "path": [leg["name"] for leg in legs],
        "steps": steps,
        "folds": folds,
        "branch_points": bps,
        "legs": [{k: v for k, v in leg.items() if k not in ("branch",)} for leg in legs],
        "ended": h.ended,
        "message": h.message,
        "final": final,
        "alternatives": alts,
        "_legs_full": legs,
    }


def _summary(doc: dict) -> str:
    lines = [f"homotopy {doc['source']} -> {doc['model']}: {doc['ended']} ({doc['message']})"]
    for leg in doc["legs"]:
        n_f, n_b = len(leg["folds"]), len(leg["branch_points"])
        lines.append(
            f"  leg {leg['name']}: {leg['n_points']} points, ended {leg['ended']}, "
            f"{n_f} folds, {n_b} branch points"
        )
    if doc["final"]:
        f = doc["final"]
        lines.append(
            f"  final: {', '.join(f'{r:.10g}' for r in f['rates'])} "
            f"(residual {f['residual']:.1e}, {f['result']})"
        )
    for a in doc["alternatives"]:
        lines.append(f"  alternative: {', '.join(f'{r:.10g}' for r in a['rates'])}")
    return "\n".join(lines)


def _interrupted(args, h, t0, source: str = "") -> int:
    """Ctrl-C or SIGTERM: the legs run so far (the last one's points up to the interrupt,
    ended "interrupted"), unverified, no final gait (nothing for --save, no figure);
    printed marked partial, one line on stderr, exit 130."""
    if h is None:  # before the first leg began following
        from ..continuation.homotopy import Homotopy

        h = Homotopy(source, args.to, [], None, [], "interrupted", "interrupted")
    h.alternatives = []  # their verification (a solve each) is skipped
    doc = _doc(h, args.strides)
    doc.pop("_legs_full")
    doc.update(elapsed_s=time.perf_counter() - t0, files=[])
    n_points = sum(leg["n_points"] for leg in doc["legs"])
    finished = sum(leg["ended"] != "interrupted" for leg in doc["legs"])
    line = (
        f"homotopy: {finished} leg(s) finished, {n_points} points so far, no target-model "
        "gait yet (nothing saved); no resume: rerun to finish"
    )
    return emit_interrupted(doc, args.json, _summary(doc), line)


def cmd_homotopy(args) -> int:
    from ..continuation.homotopy import check_path, homotopy
    from ..continuation.points import Interrupted
    from ..infra.interrupt import interrupts_raised

    t0 = time.perf_counter()
    model, gait, point = load_start(args.file)
    check_release_flag(args.release, "--release")
    check_release_flag(args.via_release, "--via-release")
    if args.via_release is not None and gait.ricochet:
        raise BadInput("--via-release applies to a continuous-contact source (FILE is ricochet)")
    with interrupts_raised():
        try:
            check_path(model.name, args.to)
            h = homotopy(
                model,
                gait,
                point,
                args.to,
                args.release,
                via_release=args.via_release,
                on_point=homotopy_bar(not args.no_progress),
            )
        except ValueError as e:
            raise BadInput(str(e)) from None
        except RuntimeError as e:  # a leg's start is not a solution: the path cannot begin
            if not args.no_progress:
                sys.stderr.write("\n")
            status_line(f"jaxbrach: homotopy stopped: {e}")
            return EXIT_FAILED
        except KeyboardInterrupt as e:
            if not args.no_progress:
                sys.stderr.write("\n")
            h = e.partial if isinstance(e, Interrupted) else None
            return _interrupted(args, h, t0, model.name)
        if not args.no_progress:
            sys.stderr.write("\n")
        try:
            return _finish(args, h, t0)
        except KeyboardInterrupt:  # verifying the target gaits: the path itself is done
            h.final, h.ended, h.message = None, "interrupted", "interrupted while verifying"
            return _interrupted(args, h, t0)


def _finish(args, h, t0) -> int:
    """The verified result: printed, --save and --out written."""
    from ..files.solution import save_solution

    doc = _doc(h, args.strides)
    legs_full = doc.pop("_legs_full")
    files = []
    if args.save and doc["final"] is not None:
        files.append(save_solution(args.save, h.final[0], h.final[1], doc["final"]))
    if args.out and not args.no_figures:
        from ..viz.branch import plot_path

        files.append(
            plot_path(legs_full, Path(args.out) / "branch.png", title=f"{h.source} -> {h.target}")
        )
    for f in files:
        status_line(f"wrote {f}")
    doc.update(elapsed_s=time.perf_counter() - t0, files=files)
    emit(doc, args.json, _summary(doc), environment=True)
    return EXIT_OK if doc["final"] is not None and doc["final"]["converged"] else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach homotopy`."""
    sp = sub.add_parser(
        "homotopy",
        help="carry a gait to a richer model (two-link -> three-link -> five-link)",
        description="Carry the gait in FILE to the model --to through the exact embeddings "
        "(docs/physics.md, 'Homotopies between models': torso.com from 0 for two -> three "
        "links; elbow.compliance from ~0 for three -> five links), each a continuation with "
        "the rates solved; with --release, the path also continues the release angle (a "
        "continuous-contact source first follows its ricochet family). Exit 0 when a "
        "target-model gait was reached. " + NO_RESUME,
    )
    sp.add_argument("file", metavar="FILE", help="a solution file of the source model")
    sp.add_argument("--to", required=True, metavar="MODEL", help="three-link or five-link")
    sp.add_argument("--release", type=float, metavar="DEG", help="target release angle (degrees)")
    sp.add_argument(
        "--via-release",
        type=float,
        metavar="DEG",
        help="continuous source: change the model at this release angle",
    )
    sp.add_argument(
        "--strides", type=int, default=3, help="strides simulated to verify (default 3)"
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--save", metavar="FILE", help="write the final gait as a solution file")
    sp.add_argument("--out", metavar="DIR", help="write branch.png (the whole path)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    sp.add_argument("--no-figures", action="store_true", help="no figures")
    sp.set_defaults(func=cmd_homotopy)
