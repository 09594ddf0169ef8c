"""`continue FILE... --distributed` and `simulate FILE --grid ... --distributed`: the batched
commands over the processes of a jax.distributed cluster (`cli.cluster.run_on_cluster`:
the join, liveness, failures and their one-line messages, as for `search --distributed`).

Every process reads the same inputs and runs its `share` of the items -- the solution files
of `continue` (file k on process k mod P), the grid points of `simulate --grid` (point k on
process k mod P, in whole compiled batches of its own, padded as one process pads its
last) -- and hands its per-item results to process 0 as JSON (`distributed.gather`), which
prints and writes what one process would (in the input order), plus `processes` in the
JSON.  The others print one line on stderr and write nothing.  An interrupt stops every
process (a distributed run keeps no partial result: rerun it).
"""

from __future__ import annotations

import time
from pathlib import Path

from .cluster import other_process_line, run_on_cluster
from .common import EXIT_FAILED, EXIT_OK, BadInput, _emit, _progress

# the arguments of `continue` and `simulate` that decide what the processes compute and
# send (the digest every process checks against process 0's: the same job everywhere);
# output paths only as given or not (they may differ from host to host)
CONTINUE_ARGS = ("param", "to", "fix_rate", "method", "ds", "ds_min", "max_points", "strides")
CONTINUE_ARGS += ("batched",)
SIMULATE_ARGS = ("perturb", "grid", "strides")


def _what(args, names, given=()) -> dict:
    return {**{k: getattr(args, k) for k in names}, **{k: bool(getattr(args, k)) for k in given}}


# ---------------------------------------------------------------------------- continue
def cmd_continue_distributed(args, files: list[str], t0: float) -> int:
    """`jaxbrach continue FILE... --distributed`: each process follows the families of its
    share of the files; process 0 prints and writes what one process would."""
    if len(files) < 2:
        raise BadInput(
            "--distributed splits several solution files (or a folder of them) across the "
            f"processes, one family each: got {len(files)} file; run one family without "
            "--distributed"
        )
    _check_continue_args(args)

    def work(cluster, line):
        from ..distributed.cluster import share
        from ..distributed.gather import gather_items, job_digest
        from .continuation import _load

        for f in files:  # every file loaded on every process: a bad one is process 0's too
            _load(f)
        what = _what(args, CONTINUE_ARGS, given=("save", "out", "save_points"))
        cluster.agree(job_digest("continue", what, files))
        rows = share(len(files), cluster.process_id, cluster.num_processes)
        mine = _continue_share(cluster, line, args, [files[k] for k in rows])
        items = gather_items(cluster, len(files), mine, {})
        if not cluster.is_main:
            done = f"continued {len(rows)} of {len(files)} families"
            return lambda: other_process_line(cluster, done, time.perf_counter() - t0)
        return lambda: _continue_output(args, items, t0, cluster.num_processes)

    return run_on_cluster(args, "continuation", work)


def _check_continue_args(args) -> None:
    """The checks that need no model (before the join: no JAX computation)."""
    from .continuation import _settings

    _settings(args)
    if args.batched and args.fix_rate:
        raise BadInput("--fix-rate is not available with --batched")


def _continue_share(cluster, line, args, files: list[str]) -> list[dict]:
    """This process's families: {"doc": the family's object, "files": `family_files`}
    each.  Process 0 shows its progress line (and looks at the others after every point)."""
    from .continuation import _batched, _one, _reports, family_files

    main = cluster.is_main
    if args.batched and len(files) > 1:
        fams = _batched(files, args, announce=main)
    else:
        show = main and not args.no_progress
        check = line.wrap(lambda br: cluster.check(), is_open=lambda br: show)
        fams = []
        for f in files:
            try:
                fams.append(_one(f, args, f"{Path(f).name} {args.param}", check, show))
            finally:
                line.open = False  # `_one` ended its progress line
    out = []
    for fam in fams:
        cluster.check()
        doc = _reports(fam, args.strides)
        out.append({"doc": doc, "files": family_files(fam, doc, args)})
    return out


def _continue_output(args, items: list[dict], t0: float, processes: int) -> int:
    """Process 0: write and print every family's result, as one process would."""
    from .continuation import _document, write_families

    docs = [it["doc"] for it in items]
    written = write_families([it["files"] for it in items], docs, args)
    for w in written:
        _progress(f"wrote {w}")
    out, text = _document(docs, written, t0)
    _emit({**out, "processes": processes}, args.json, text, environment=True)
    return EXIT_OK if all(d["ended"] == "reached" for d in docs) else EXIT_FAILED


# ---------------------------------------------------------------------------- simulate
def cmd_simulate_distributed(args) -> int:
    """`jaxbrach simulate FILE --grid ... --distributed`: each process simulates its share
    of the grid points; process 0 prints the JSON and writes the map of one process."""
    t0 = time.perf_counter()

    def work(cluster, line):
        from ..distributed.cluster import share
        from ..distributed.gather import gather_items, job_digest
        from .simulate import _load, _perturbations, grid_points, head_doc

        model, gait, rates, release, release_deg = _load(args)
        base, axes = _perturbations(args, model.n)
        points = grid_points(model, base, axes)
        cluster.agree(job_digest("simulate", _what(args, SIMULATE_ARGS), [args.file]))
        rows = share(len(points), cluster.process_id, cluster.num_processes)
        sims = _simulate_share(cluster, line, args, (model, gait, rates, release), points, rows)
        mine = [{"entry": s.summary(), "ok": bool(s.ok)} for s in sims]
        items = gather_items(cluster, len(points), mine, {})
        if not cluster.is_main:
            done = f"simulated {len(rows)} of {len(points)} grid points"
            return lambda: other_process_line(cluster, done, time.perf_counter() - t0)
        head = head_doc(args, model, gait, rates, release_deg, base)
        return lambda: _simulate_output(args, head, axes, points, items, cluster.num_processes)

    return run_on_cluster(args, "grid simulation", work)


def _simulate_share(cluster, line, args, gait_args, points, rows) -> list:
    """This process's grid points simulated (`simulate._grid_chunks`: whole batches of
    --batch, the last padded); process 0 shows its progress line and looks at the others
    after every stride."""
    from .simulate import _grid_chunks, _progress_bar

    bar = None
    if cluster.is_main:
        show = _progress_bar(not args.no_progress)
        shown = show is not None

        def step(*a):
            if shown:
                show(*a)
            cluster.check()

        bar = line.wrap(step, is_open=lambda *a: shown)
    sims: list = []
    mine = [points[k] for k in rows]
    _grid_chunks(*gait_args, mine, args.strides, args.batch, bar, sims)
    line.end()
    return sims


def _simulate_output(args, head, axes, points, items, processes: int) -> int:
    """Process 0: the grid's JSON (or table) and --out's stability map, as one process."""
    from .simulate import grid_doc, grid_output

    out = grid_doc(head, axes, [it["entry"] for it in items], [it["ok"] for it in items])
    out["processes"] = processes
    return grid_output(args, out, points)
