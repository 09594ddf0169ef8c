"""`jaxbrach simulate`: a saved gait simulated stride after stride on the stride map, from its
own start, a perturbed start (`--perturb`) or a whole grid of them (`--grid`)."""

from __future__ import annotations

import math
import os
import sys

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    NO_RESUME,
    BadInput,
    emit,
    emit_interrupted,
    load_gait_file,
    solve_hint,
)
from .progress import grid_bar, stride_bar


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _head(doc: dict) -> str:
    rel = f", release {doc['release_deg']:.6g}°" if doc["release_deg"] is not None else ""
    pert = doc.get("perturbation")
    spec = " perturbed " + " ".join(pert["spec"]) if pert and pert["spec"] else ""
    return f"{doc['model']} {doc['gait']}{rel}{spec}"


def _summary(doc: dict) -> str:
    lines = [
        f"{_head(doc)}: {len(doc['strides'])} stride(s), outcome {doc['outcome']}, "
        f"energy lost {_fmt(doc['energy_lost'], '.3e')} J",
        f"  {doc['reason']}",
        f"  {'#':>2}  {'energy (J)':>14}  {'lost (J)':>9}  {'catch v':>8}  {'catch t':>9}  "
        f"{'stride (m)':>12}  {'period. err':>11}  notes",
    ]
    for i, s in enumerate(doc["strides"], 1):
        notes = [k for k in ("missed", "fell") if s[k]]
        if s["status"] != "successful":
            notes.append(s["status"])
        lines.append(
            f"  {i:>2}  {_fmt(s['energy'], '14.9f')}  {_fmt(s['energy_lost'], '9.2e')}  "
            f"{_fmt(s['catch_speed'], '8.1e')}  {_fmt(s['catch_time'], '9.6f')}  "
            f"{_fmt(s['stride_length'], '12.9f')}  {_fmt(s['periodicity_error'], '11.1e')}  "
            f"{' '.join(notes)}"
        )
    if doc["result"] != "simulated":
        lines.append(f"  {doc['result']}")
    return "\n".join(lines)


def _grid_summary(doc: dict, labels: list[str]) -> str:
    counts = ", ".join(f"{k} {v}" for k, v in doc["outcomes"].items())
    lines = [
        f"{_head(doc)}: {len(doc['map'])} grid point(s) x {doc['strides_requested']} "
        f"stride(s): {counts}",
        f"  {'perturbation':<32}  {'outcome':<9}  {'survived':>8}  {'lost (J)':>9}",
    ]
    for e, label in zip(doc["map"], labels, strict=True):
        lines.append(
            f"  {label:<32}  {e['outcome']:<9}  {e['strides_survived']:>8}  "
            f"{_fmt(e['energy_lost'], '9.2e')}"
        )
    if "figure" in doc:
        lines.append(f"  wrote {doc['figure']}")
    return "\n".join(lines)


def load_simulated(args):
    """(model, gait, rates, release rad or None, release_deg, start) of FILE, where `start`
    says whether FILE's start is a gait (`stability.simulate.start_check`): one that is not
    is bad input unless --start-anyway."""
    from ..stability.simulate import record_of, start_check
    from ..stride.simulation import NotAGait

    model, gait, rates, release_deg, doc = load_gait_file(args.file)
    release = math.radians(release_deg) if release_deg is not None else None
    try:
        start = start_check(model, gait, rates, release_deg, record_of(doc), not args.start_anyway)
    except NotAGait as e:
        hint = solve_hint(model, gait, rates, release_deg)
        raise BadInput(
            f"{args.file}: {e.what}; {hint}, or give --start-anyway to simulate this start"
        ) from None
    return model, gait, rates, release, release_deg, start


def perturbations_from_args(args, n):
    """(the combined --perturb, the grid axes) of the arguments."""
    from ..stability.simulate import perturbation_of
    from ..stride.specs import parse_grid_axis

    try:
        base = perturbation_of(args.perturb, n, "--perturb")
        axes = [parse_grid_axis(spec, n) for spec in args.grid or []]
    except ValueError as e:
        raise BadInput(str(e)) from None
    if args.out is not None and not axes:
        raise BadInput("--out writes the stability map of a --grid run: give --grid")
    if args.out is not None and len(axes) > 2:
        raise BadInput(f"--out plots grids of 1 or 2 dimensions, got {len(axes)} --grid axes")
    if args.batch < 1:
        raise BadInput(f"--batch must be >= 1, got {args.batch}")
    return base, axes


def _grid_doc(head, axes, sims) -> dict:
    from ..stability.simulate import grid_doc

    return grid_doc(head, axes, [s.summary() for s in sims], [s.ok for s in sims])


def grid_output(args, out: dict, points) -> int:
    """Write --out's stability map, print the grid's JSON or table; the exit status."""
    if args.out is not None:
        from ..viz.stability_map import plot_stability_map

        out["figure"] = plot_stability_map(out, os.path.join(args.out, "stability-map.png"))
    emit(out, args.json, _grid_summary(out, [p.label() for p in points]))
    return EXIT_OK if out["result"] == "simulated" else EXIT_FAILED


def grid_points(model, base, axes) -> list:
    """The grid's perturbations, in order."""
    from ..stride.perturb import grid_perturbations

    try:
        return grid_perturbations(axes, model.n, base)
    except ValueError as e:
        raise BadInput(str(e)) from None


def _run_grid(args, head, model, gait, rates, release, base, axes) -> int:
    from ..stability.simulate import simulate_in_batches

    points = grid_points(model, base, axes)
    bar = grid_bar(not args.no_progress)
    sims: list = []
    try:
        simulate_in_batches(
            model, gait, rates, release, points, args.strides, args.batch, bar, sims,
            args.strategy,
        )  # fmt: skip
    except KeyboardInterrupt:  # the batches finished: their grid points, no figure
        out = {**_grid_doc(head, axes, sims), "points_done": len(sims)}
        out["points_total"] = len(points)
        if not sims:
            out["result"] = "interrupted"
        line = (
            f"simulate: {len(sims)}/{len(points)} grid points done (whole batches of "
            f"{args.batch}); no stability map written; no resume: rerun to finish"
        )
        text = _grid_summary(out, [p.label() for p in points[: len(sims)]])
        return emit_interrupted(out, args.json, text, line, progress_open=bar is not None)
    if bar is not None:
        sys.stderr.write("\n")  # end the progress line
    return grid_output(args, _grid_doc(head, axes, sims), points)


def check_args(args) -> None:
    """The checks of `args` that need no JAX (made before a cluster is joined)."""
    from .cluster import check_cluster_args

    check_cluster_args(args)
    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    if args.distributed and not args.grid:
        raise BadInput(
            "--distributed splits the points of a --grid across the processes: give --grid "
            "(one simulation runs on one process)"
        )


def head_doc(args, model, gait, rates, release_deg, base, start: dict) -> dict:
    """The keys of `simulate`'s JSON object that say what was simulated (`start`: whether
    it is a gait, `load_simulated`)."""
    from ..stability.simulate import head_doc as head

    return {**head(model, gait, rates, release_deg, args.strides, base), **start}


def cmd_simulate(args) -> int:
    from ..infra.interrupt import interrupts_raised

    check_args(args)
    model, gait, rates, release, release_deg, start = load_simulated(args)
    base, axes = perturbations_from_args(args, model.n)
    head = head_doc(args, model, gait, rates, release_deg, base, start)
    with interrupts_raised():
        if axes:
            return _run_grid(args, head, model, gait, rates, release, base, axes)
        return _run_strides(args, head, model, gait, rates, release, base)


def _run_strides(args, head, model, gait, rates, release, base) -> int:
    import numpy as np

    from ..stability.simulate import strides_doc
    from ..stride.simulation import (
        Simulation,
        grid_gait_arrays,
        initial_state,
        run_outcome,
        simulate_gait,
    )

    pert = base if base.specs else None
    done: list = []
    bar = stride_bar(not args.no_progress and args.strides > 1)

    def on_stride(k, rec):
        done.append(rec)
        if bar is not None:
            bar(k + 1, args.strides)

    try:
        sim = simulate_gait(
            model, gait, rates, release, args.strides, perturbation=pert, on_stride=on_stride
        )
    except KeyboardInterrupt:  # the strides finished so far
        r, _ = grid_gait_arrays(model, gait, rates, release)
        start = np.asarray(initial_state(model, r) if pert is None else pert.start(model, r), float)
        ok = all(s["status"] == "successful" for s in done)
        e0 = float(model.energy(start))
        sim = Simulation(done, run_outcome(done, ok, e0), ok, None, start, pert, e0)
        out = strides_doc(model, head, sim)
        if not done:
            out.update(outcome="interrupted", result="interrupted", reason="interrupted")
        line = f"simulate: {len(done)}/{args.strides} strides done; no resume: rerun to finish"
        return emit_interrupted(out, args.json, _summary(out), line, progress_open=bar is not None)
    if bar is not None:
        sys.stderr.write("\n")
    out = strides_doc(model, head, sim)
    emit(out, args.json, _summary(out))
    return EXIT_OK if sim.ok else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach simulate`."""
    from .names import GRID_CHUNK  # (not from stride/: it imports the heavy dynamics)

    sp = sub.add_parser(
        "simulate",
        help="simulate a saved gait stride after stride, perturbed or over a grid of "
        "perturbations (plastic catches)",
        description="Simulate a gait from a solution file stride after stride on the whole-"
        "stride map: the catch located as an event (not assumed by symmetry), perfectly "
        "plastic when the hand arrives with speed (the energy lost reported), the hands "
        "swapped, each stride ending at the next theta_1 = 0 crossing. --perturb changes the "
        "mid-swing start; --grid simulates a whole grid of perturbations at once (one "
        "batch at a time). Outcome: periodic (every stride within 1e-7 of the gait), missed "
        "(the last stride caught nothing: the swing hand stopped reaching its hold), bounded "
        "(no energy lost, not periodic), settled (energy lost, then the last stride repeats "
        "the one before to 1e-6), decaying (keeps catching and losing energy), fell (no hold "
        "in flight), failed (integration); reason: the sentence that says why. Exit 0 when "
        "the simulation ran (a grid: when any point ran), 1 if the integration failed, 2 bad "
        "input. " + NO_RESUME,
    )
    sp.add_argument("file", metavar="FILE", help="a solution file (`jaxbrach solve --save`)")
    sp.add_argument(
        "--perturb",
        action="append",
        metavar="SPEC",
        help="perturb the start: energy=REL (scale the rates so the kinetic energy changes "
        "by REL, relative) or rate=I:DELTA (add DELTA 1/s to rate I, 1-based); repeatable, "
        "combined into one start",
    )
    sp.add_argument(
        "--grid",
        action="append",
        metavar="SPEC",
        help="a grid axis: energy=LO:HI:N or rate=I:LO:HI:N (N evenly spaced values); "
        "repeatable: the Cartesian product, each point combined with --perturb",
    )
    sp.add_argument("--strides", type=int, default=3, help="strides to simulate (default 3)")
    sp.add_argument(
        "--out",
        metavar="DIR",
        help="with --grid (1 or 2 axes): write DIR/stability-map.png",
    )
    sp.add_argument(
        "--batch",
        type=int,
        default=GRID_CHUNK,
        metavar="B",
        help=f"grid points per batch (default {GRID_CHUNK})",
    )
    sp.add_argument(
        "--strategy",
        choices=("auto", "map", "vmap"),
        default="auto",
        help="how --grid steps a batch: map (each point through the one-stride program; "
        "CPU default), vmap (the batch in one vmapped program; GPU default) or auto",
    )
    sp.add_argument(
        "--start-anyway",
        action="store_true",
        help="simulate FILE's start even if it is not a gait (one stride from it does not "
        "come back within 1e-6, or its solve did not converge; refused otherwise); the "
        "output's start_is_gait says which",
    )
    sp.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    from .cluster import add_cluster_args

    add_cluster_args(sp)
    sp.set_defaults(func=cmd_simulate)
