"""`jaxbrach continue`: follow a gait's family through a parameter."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    NO_RESUME,
    BadInput,
    check_to_flag,
    emit,
    emit_interrupted,
    solve_hint,
    status_line,
)
from .progress import branch_bar


def load_start(path):
    from ..files.solution import load_solution

    try:
        model, gait, doc = load_solution(path)
    except ValueError as e:
        raise BadInput(str(e)) from None
    rates = [float(r) for r in doc["rates"]]
    if len(rates) != model.n:
        raise BadInput(f"{path}: {len(rates)} rates, {model.name} needs {model.n}")
    point = rates + ([math.radians(float(doc["release_deg"]))] if gait.ricochet else [])
    if doc.get("converged") is False:  # the file says so: refused before anything compiles
        res = doc.get("residual")
        words = f" (residual {res:.2g})" if isinstance(res, (int, float)) else ""
        hint = solve_hint(model, gait, rates, doc.get("release_deg"))
        raise BadInput(
            f"{path}: not a gait of the {model.name} model ({gait.kind}): its solve did not "
            f"converge{words}; {hint}"
        )
    return model, gait, point


def input_files(files) -> list[str]:
    """The solution files named, a folder standing for its solution-*.json files."""
    out = []
    for f in files:
        p = Path(f)
        if p.is_dir():
            found = sorted(p.glob("solution-*.json"), key=lambda q: (len(q.name), q.name))
            if not found:
                raise BadInput(f"{f} is a folder without solution-*.json files")
            out += [str(q) for q in found]
        else:
            out.append(f)
    return out


def settings_from_args(args):
    from ..continuation.points import Continuation

    kw = {"max_points": args.max_points, "method": args.method}
    if args.ds is not None:
        kw.update(ds=args.ds)
    if args.ds_min is not None:
        kw.update(ds_min=args.ds_min)
    if args.max_points < 2:
        raise BadInput(f"--max-points must be >= 2, got {args.max_points}")
    if args.ds is not None and not (math.isfinite(args.ds) and args.ds > 0):
        raise BadInput(f"--ds must be a positive number, got {args.ds}")
    if args.ds is not None:  # a first step above the default largest one raises that bound
        kw.update(ds_max=max(Continuation.ds_max, args.ds))
    try:
        return Continuation(**kw)
    except ValueError as exc:  # e.g. --ds-min above --ds
        raise BadInput(f"{exc} (set by --ds and --ds-min)") from None


def _fixed(items, n) -> tuple[int, ...]:
    out = []
    for item in items or []:
        try:
            i = int(item)
        except ValueError:
            raise BadInput(f"--fix-rate takes a 1-based rate index, got {item!r}") from None
        if not 1 <= i <= n:
            raise BadInput(f"--fix-rate index {i} out of range: this model has rates 1..{n}")
        out.append(i - 1)
    return tuple(out)


def continue_one(path, args, label, on_point=None, show_progress=None):
    """Continue the gait in `path` (`on_point(branch)` also after every point; the progress
    line unless --no-progress or `show_progress` False)."""
    from ..continuation.run import continue_gait
    from ..judge.report import preload_report
    from ..stride.simulation import NotAGait

    model, gait, point = load_start(path)
    if not getattr(args, "distributed", False):  # (a cluster's processes load their own)
        preload_report(model, gait)  # the final point's report: loaded while the branch runs
    settings, fixed = settings_from_args(args), _fixed(args.fix_rate, model.n)  # bad: exit 2
    show = not args.no_progress if show_progress is None else show_progress
    drawn: list = []  # the progress line, once begun, is ended (and not before)
    bar = branch_bar(show, label)
    if bar is not None:
        bar = _both(bar, drawn.append)
    if on_point is not None:
        bar = _both(bar, on_point)
    try:
        return continue_gait(
            model, gait, point, args.param, args.to, fix_rates=fixed, settings=settings,
            on_point=bar, check=not args.start_anyway,
        )  # fmt: skip
    except NotAGait as e:  # in the flags' words: the command that makes it a gait
        release = math.degrees(point[model.n]) if gait.ricochet else None
        hint = solve_hint(model, gait, point[: model.n], release)
        raise BadInput(f"{path}: {e.what}; {hint}, or give --start-anyway") from None
    except ValueError as e:
        raise BadInput(f"{path}: {e}") from None
    except RuntimeError as e:  # the start is no solution here: a result, not bad input
        return _Failed(model, gait, args.param, str(e))
    finally:
        if drawn:
            sys.stderr.write("\n")


def _both(first, then):
    if first is None:
        return then
    return lambda br: (first(br), then(br))


def continue_batched(files, args, announce: bool = True) -> list:
    """Every family through one vmapped corrector per step (`continuation.batch`)."""
    from ..continuation.batch import continue_many

    if args.fix_rate:
        raise BadInput("--fix-rate is not available with --batched")
    members = [load_start(f) for f in files]
    if announce:
        status_line(f"continuing {len(members)} families at once (one batched corrector)")
    out = continue_many(members, args.param, args.to, settings=settings_from_args(args))
    fams = []
    for (model, gait, _), fam in zip(members, out, strict=True):
        if isinstance(fam, ValueError):
            raise BadInput(str(fam))
        fams.append(
            _Failed(model, gait, args.param, str(fam)) if isinstance(fam, Exception) else fam
        )
    return fams


class _Failed:
    """A family that could not start (its start does not correct to a solution)."""

    def __init__(self, model, gait, param, message):
        self.model, self.gait, self.param, self.message = model, gait, param, message

    def doc(self) -> dict:
        return {
            "model": self.model.name,
            "gait": self.gait.kind,
            "start_gait": self.gait.kind,
            "param_name": self.param,
            "parameters": self.model.parameters(),
            "branch": [],
            "folds": [],
            "branch_points": [],
            "ended": "start_failed",
            "message": self.message,
            "end_gait": None,
            "final": None,
            "n_points": 0,
        }


def family_reports(fam, strides: int):
    if isinstance(fam, _Failed):
        return fam.doc()
    from ..continuation.family import as_solution, family_dict
    from ..judge.report import solution_report

    final = fam.branch.final
    n_state = 2 * (fam.model.n + 2) if fam.gait.ricochet else 2 * fam.model.n
    final_rep = solution_report(fam.model_at(final), fam.gait, as_solution(final, n_state), strides)
    end_rep = None
    if fam.end_gait is not None:
        end_rep = solution_report(fam.end_model, fam.end_gait_def, fam.end_gait, strides)
    return family_dict(fam, final_rep, end_rep)


def family_files(fam, doc: dict, args) -> dict:
    """What `--save` and `--save-points` write of one family, as solution documents (JSON,
    so that another process can hand them to process 0): {"failed": True} for a family that
    could not start; "final" (--save), "end_gait" (--out DIR, at a zero-flight end) and
    "points" (--out DIR --save-points) when asked."""
    if isinstance(fam, _Failed):
        return {"failed": True}
    from ..files.solution import solution_document

    out: dict = {"failed": False}
    if args.save and doc["final"] is not None:
        out["final"] = solution_document(fam.model_at(fam.branch.final), fam.gait, doc["final"])
    if args.out and doc["end_gait"] is not None:  # the continuous gait at zero flight
        out["end_gait"] = solution_document(fam.end_model, fam.end_gait_def, doc["end_gait"])
    if args.out and args.save_points:
        out["points"] = [
            solution_document(
                fam.model_at(p), fam.gait, {**d, "converged": True, "crossing": fam.gait.crossing}
            )
            for p, d in zip(fam.branch.points, doc["branch"], strict=True)
        ]
    return out


def _write_outputs(fams, docs, args) -> list[str]:
    files = [family_files(f, d, args) for f, d in zip(fams, docs, strict=True)]
    return write_families(files, docs, args)


def write_families(files: list[dict], docs: list[dict], args) -> list[str]:
    """Write what `--save`, `--out` (`--save-points`, the figure) ask for of the families
    (`family_files` each, and their documents); the paths written."""
    from ..files.atomic import write_json_atomic

    kept = [(f, d) for f, d in zip(files, docs, strict=True) if not f["failed"]]
    written: list[str] = []
    if not kept:
        return written
    if args.save and kept[0][1]["final"] is not None:
        written.append(write_json_atomic(args.save, kept[0][0]["final"]))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        for k, (f, _) in enumerate(kept):
            if "end_gait" in f:
                name = f"family-{k + 1}-end-gait.json" if len(kept) > 1 else "end-gait.json"
                written.append(write_json_atomic(out / name, f["end_gait"]))
        if args.save_points:
            for k, (f, _) in enumerate(kept):
                for i, point in enumerate(f["points"]):
                    name = (
                        f"family-{k + 1}-point-{i + 1}.json"
                        if len(kept) > 1
                        else f"point-{i + 1}.json"
                    )
                    written.append(write_json_atomic(out / name, point))
        if not args.no_figures:
            from ..viz.branch import plot_atlas, plot_branch

            if len(kept) == 1:
                written.append(plot_branch(kept[0][1], out / "branch.png"))
            else:
                written.append(plot_atlas([d for _, d in kept], out / "atlas.png"))
    return written


def _rates(rates, digits: int = 8) -> str:
    return ", ".join(f"{r:.{digits}g}" for r in rates)


def _summary(doc: dict) -> str:
    unit = "°" if doc["param_name"] == "release" else ""
    if not doc["branch"]:
        return f"{doc['model']} {doc['gait']}: no family ({doc['message']})"
    first, last = doc["branch"][0], doc["branch"][-1]
    lines = [
        f"{doc['model']} {doc['start_gait']} -> {doc['gait']} family in {doc['param_name']}: "
        f"{doc['n_points']} points, {first['param']:.6g}{unit} .. {last['param']:.6g}{unit}",
        f"  ended: {doc['ended']} ({doc['message']})",
    ]
    for f in doc["folds"]:
        lines.append(f"  fold at {f['param']:.8g}{unit}, rates {_rates(f['rates'])}")
    for b in doc["branch_points"]:
        lines.append(f"  branch point at {b['param']:.8g}{unit}, rates {_rates(b['rates'])}")
    if doc["end_gait"]:
        lines.append(f"  zero-flight end: continuous gait {_rates(doc['end_gait']['rates'], 10)}")
    fin = doc["final"]
    lines.append(f"  final: rates {_rates(fin['rates'], 10)} (residual {fin['residual']:.1e})")
    return "\n".join(lines)


def continue_document(docs, written, t0) -> tuple[dict, str]:
    """The JSON object and the text of `continue` (one family, or "families")."""
    if len(docs) == 1:
        out = {**docs[0], "elapsed_s": time.perf_counter() - t0, "files": written}
        return out, _summary(docs[0])
    out = {"families": docs, "elapsed_s": time.perf_counter() - t0, "files": written}
    return out, "\n".join(_summary(d) for d in docs)


def _partial_doc(fam) -> dict:
    """A family's object without the verification (an interrupt: exit soon): `final` is
    its last point, unverified, `end_gait` null."""
    if isinstance(fam, _Failed):
        return fam.doc()
    from ..continuation.family import family_dict, point_dict

    final = point_dict(fam, fam.branch.final)
    final.update(converged=True, crossing=fam.gait.crossing, verified=False, partial=True)
    return family_dict(fam, final, None)


def _interrupted(args, fams: list, exc: KeyboardInterrupt, n_files: int, t0) -> int:
    """Ctrl-C or SIGTERM: the families finished and the one being followed (its points so
    far, ended "interrupted"), unverified, printed and written (--save, --save-points)
    marked partial; one line on stderr; exit 130."""
    import argparse

    from ..continuation.points import Interrupted

    done = len(fams)
    if isinstance(exc, Interrupted) and not any(f is exc.partial for f in fams):
        fams = [*fams, exc.partial]
    docs = [_partial_doc(f) for f in fams]
    written = _write_outputs(fams, docs, argparse.Namespace(**{**vars(args), "no_figures": True}))
    n_points = sum(d["n_points"] for d in docs)
    out, text = (
        continue_document(docs, written, t0) if docs else ({"families": []}, "no family yet")
    )
    saved = f"wrote {', '.join(written)} (partial)" if written else "no files written"
    line = (
        f"continue: {done}/{n_files} families finished, {n_points} branch points so far; "
        f"{saved}; no resume: rerun to finish"
    )
    return emit_interrupted(out, args.json, text, line)


def cmd_continue(args) -> int:
    from ..infra.interrupt import interrupts_raised
    from .cluster import check_cluster_args

    check_cluster_args(args)
    check_to_flag(args)
    t0 = time.perf_counter()
    files = input_files(args.files)
    fams: list = []
    with interrupts_raised():
        try:
            if args.batched and len(files) > 1:
                fams = continue_batched(files, args)
            else:
                for f in files:
                    fams.append(continue_one(f, args, f"{Path(f).name} {args.param}"))
            docs = [family_reports(fam, args.strides) for fam in fams]
            written = _write_outputs(fams, docs, args)
        except KeyboardInterrupt as e:
            return _interrupted(args, fams, e, len(files), t0)
    for w in written:
        status_line(f"wrote {w}")
    reached = all(d["ended"] == "reached" for d in docs)
    out, text = continue_document(docs, written, t0)
    emit(out, args.json, text, environment=True)
    return EXIT_OK if reached else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach continue`."""
    sp = sub.add_parser(
        "continue",
        help="follow a gait's family through a parameter (pseudo-arclength continuation)",
        description="Pseudo-arclength continuation of the gait in FILE (a solution file; "
        "several files or a search's --out folder: one family each) through --param: "
        "`release` (degrees; from a continuous-contact gait: the ricochet family it is the "
        "zero-flight end of), `rate:I` or a named model parameter (`jaxbrach params MODEL`). "
        "Folds and branch points are located and reported. Exit 0 when --to was reached, 1 "
        "when the branch ended before it, 2 bad input. " + NO_RESUME,
    )
    sp.add_argument("files", nargs="+", metavar="FILE", help="solution file(s) or a folder")
    sp.add_argument(
        "--param", required=True, metavar="NAME", help="release, rate:I or a parameter name"
    )
    sp.add_argument("--to", type=float, metavar="VALUE", help="target value (release in degrees)")
    sp.add_argument(
        "--fix-rate",
        action="append",
        metavar="I",
        help="hold rate I (1-based) where the family is wider",
    )
    sp.add_argument(
        "--method",
        choices=("palc", "natural"),
        default="palc",
        help="pseudo-arclength (default: passes folds) or natural-parameter steps",
    )
    sp.add_argument("--ds", type=float, help="first arclength step (scaled units, default 0.05)")
    sp.add_argument("--ds-min", type=float, help="smallest step before giving up (default 1e-4)")
    sp.add_argument(
        "--max-points", type=int, default=300, help="points per branch at most (default 300)"
    )
    sp.add_argument(
        "--strides", type=int, default=3, help="strides simulated to verify final (default 3)"
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--save", metavar="FILE", help="write the final gait as a solution file")
    sp.add_argument(
        "--out",
        metavar="DIR",
        help="write branch.png (atlas.png for several files), and end-gait.json: the "
        "continuous gait at a zero-flight end",
    )
    sp.add_argument(
        "--save-points", action="store_true", help="with --out: a solution file per point"
    )
    sp.add_argument(
        "--batched",
        action="store_true",
        help="several files: one vmapped corrector for all families per step (for GPUs; on "
        "a CPU one family at a time is faster)",
    )
    sp.add_argument(
        "--start-anyway",
        action="store_true",
        help="follow the family from wherever Newton corrects FILE's start (refused when that "
        "moves it by more than 1e-6: FILE is then no gait)",
    )
    sp.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    sp.add_argument("--no-figures", action="store_true", help="no figures")
    from .cluster import add_cluster_args

    add_cluster_args(sp)
    sp.set_defaults(func=cmd_continue)
