"""`jaxbrach stability`: Floquet multipliers of a gait's stride map (where it is smooth)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    emit,
    load_gait_file,
    solve_hint,
    status_line,
)


def _load_gait(path):
    """(model, gait, rates, release rad or None) of a solution file."""
    model, gait, rates, rel, _ = load_gait_file(path)
    return model, gait, rates, math.radians(rel) if rel is not None else None


def _load_branch(path) -> dict:
    from ..files.branch import branch_points
    from ..files.solution import read_json_file

    try:
        doc = read_json_file(path, "branch")
    except ValueError as e:
        raise BadInput(str(e)) from None
    try:
        branch_points(doc)
    except (ValueError, TypeError) as e:
        raise BadInput(f"{path} {e}") from None
    return doc


def _mu_text(f: dict) -> list[str]:
    lines = []
    for (re, im), mag, arg, k in zip(
        f["multipliers"], f["abs"], f["arg_deg"], f["krein"] or [0] * len(f["abs"]), strict=True
    ):
        krein = f", Krein {k:+d}" if k else ""
        lines.append(f"  mu = {re:+.9f} {im:+.9f}i   |mu| {mag:.9f}  arg {arg:+.4f} deg{krein}")
    return lines


def _gait_text(doc: dict) -> str:
    rel = f", release {doc['release_deg']:.6g} deg" if doc["release_deg"] is not None else ""
    head = (
        f"{doc['model']} {doc['gait']}{rel}, rates {', '.join(f'{r:.10g}' for r in doc['rates'])}"
    )
    if not doc["smooth"]:
        fit = doc["catch_speed_fit"]
        exp = "not measured" if fit["exponent"] is None else f"{fit['exponent']:.4f}"
        lo, hi = fit["range"]
        return (
            f"{head}: not smooth\n  {doc['reason']}\n  catch speed ~ eps^{exp} "
            f"(eps = relative kinetic energy added, {lo:g} .. {hi:g})"
        )
    lines = [f"{head}: {doc['kind']} ({doc['stability']}), max |mu| {doc['max_abs']:.9f}"]
    lines += _mu_text(doc) if doc["multipliers"] else [f"  no multipliers: {doc['note']}"]
    if doc["multipliers"]:
        fd = "-" if doc["fd_error"] is None else f"{doc['fd_error']:.1e}"
        lines.append(
            f"  det J - 1 {doc['det'] - 1:+.1e}, symplectic error {doc['symplectic_error']:.1e}, "
            f"reversibility error {doc['reversibility_error']:.1e}, AD vs FD {fd}"
        )
    return "\n".join(lines)


def _along_text(al: dict) -> str:
    head = f"along {al['param_name']} ({len(al['along'])} points):"
    if not al.get("smooth", True):  # not a row of '-' a point: why there are none, once
        return f"{head} no multipliers: {al['reason']}"
    lines = [head]
    for a in al["along"]:
        mu = ", ".join(f"{complex(*m):.6f}" for m in a["multipliers"] or [])
        lines.append(f"  {a['param']:12.6g}  {a['kind'] or a.get('error', '-'):<10}  {mu}")
    for t in al["transitions"]:
        lines.append(
            f"  {t['from']} -> {t['to']} at ~{t['param']:.6g} (between {t['between'][0]:.6g} "
            f"and {t['between'][1]:.6g}; {t['method']})"
        )
    return "\n".join(lines)


class _NoGait(Exception):
    """The file's start is no gait of the stride map (exit 1, one line)."""


def _gait_doc(args) -> dict:
    from ..stability.floquet import floquet
    from ..stride.simulation import NotAGait

    model, gait, rates, rel = _load_gait(args.file)
    try:
        f = floquet(model, gait, rates, rel, fd=not args.no_fd)
    except NotAGait as e:
        hint = solve_hint(model, gait, rates, math.degrees(rel) if rel is not None else None)
        raise BadInput(f"{args.file}: {e.what}; {hint}") from None
    except ValueError as e:
        raise BadInput(f"{args.file}: {e}") from None
    except RuntimeError as e:  # no gait of the stride map: a result, not bad input
        raise _NoGait(f"{args.file}: {e}") from None
    return {
        "model": model.name,
        "gait": gait.kind,
        "release_deg": math.degrees(rel) if rel is not None else None,
        "rates": rates,
        **f.to_dict(),
    }


def cmd_stability(args) -> int:
    if args.file is None and args.along is None:
        raise BadInput("give a solution FILE, --along BRANCH.json, or both")
    if args.out is not None and args.along is None:
        raise BadInput("--out DIR plots the multipliers along a branch: it needs --along")
    branch = _load_branch(args.along) if args.along is not None else None
    out, text = {}, []
    if args.file is not None:
        try:
            out = _gait_doc(args)
        except _NoGait as e:
            print(f"jaxbrach: {e}", file=sys.stderr)
            return EXIT_FAILED
        text.append(_gait_text(out))
    if branch is not None:
        from ..stability.along import floquet_along

        def tick(i, n):
            if not args.no_progress:
                status_line(f"point {i}/{n}")

        al = floquet_along(branch, fd=not args.no_fd, on_point=tick)
        out |= {
            "along": al["along"],
            "along_param": al["param_name"],
            "along_smooth": al["smooth"],
            "along_reason": al["reason"],
            "transitions": al["transitions"],
        }
        if args.file is None:
            out |= {"model": al["model"], "gait": al["gait"]}
        text.append(_along_text(al))
        out["files"] = []
        if args.out is not None:
            from ..viz.floquet import plot_floquet

            out["files"].append(plot_floquet(al, Path(args.out) / "floquet.png"))
            status_line(f"wrote {out['files'][-1]}")
    emit(out, args.json, "\n".join(text))
    failed = any(a.get("error") for a in out.get("along", []))
    return EXIT_FAILED if failed else EXIT_OK


def add_parser(sub) -> None:
    """Register `jaxbrach stability`."""
    sp = sub.add_parser(
        "stability",
        help="Floquet multipliers of a gait's stride map (massless arms; massive hands: why not)",
        description="Floquet multipliers of the whole-stride map of the gait in FILE, reduced "
        "to the section theta_1 = 0 and the gait's energy level (the trivial time-shift and "
        "energy multipliers removed), from jax.jacfwd through the stride and checked against "
        "finite differences of simulated strides; classified elliptic / parabolic / "
        "hyperbolic, with Krein signs. Massive-hand models (two-, three-, five-link) have a "
        "tangential zero-speed catch, so their map is not differentiable at the gait: the "
        "answer says so, with the measured exponent of catch speed against perturbation "
        "(see `jaxbrach simulate --perturb`). --along BRANCH.json (a `jaxbrach continue "
        "--json` output) computes them at every point of a family. Exit 0 computed, 1 some "
        "branch point is no gait of the stride map, 2 bad input.",
    )
    sp.add_argument("file", nargs="?", metavar="FILE", help="a solution file (`solve --save`)")
    sp.add_argument("--along", metavar="BRANCH.json", help="a `continue --json` output")
    sp.add_argument("--out", metavar="DIR", help="with --along: write DIR/floquet.png")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument(
        "--no-fd", action="store_true", help="skip the finite-difference check (faster)"
    )
    sp.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    sp.set_defaults(func=cmd_stability)
