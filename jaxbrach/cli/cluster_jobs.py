"""`search ... --distributed`, `continue FILE... --distributed` and `simulate FILE --grid ...
--distributed`: the commands over the processes of a jax.distributed cluster
(`cli.cluster.run_on_cluster`: the join, liveness, failures and their one-line messages).
`cli.main` runs these in place of the one-process commands when --distributed is given
(`DISTRIBUTED`); they use the commands' own modules, which never import this one.

The search: every process searches its share of the guesses (`searcher.distributed`) and
process 0 finishes the search on the whole batch.  The others:
every process reads the same inputs and runs its `share` of the items -- the solution files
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

from .cluster import check_cluster_args, other_process_line, run_on_cluster
from .common import EXIT_FAILED, EXIT_OK, BadInput, check_to_flag, emit, status_line

# the arguments of `continue` and `simulate` that decide what the processes compute and
# send (the digest every process checks against process 0's: the same job everywhere);
# output paths only as given or not (they may differ from host to host)
CONTINUE_ARGS = ("param", "to", "fix_rate", "method", "ds", "ds_min", "max_points", "strides")
CONTINUE_ARGS += ("batched",)
SIMULATE_ARGS = ("perturb", "grid", "strides", "start_anyway")


def _what(args, names, given=()) -> dict:
    return {**{k: getattr(args, k) for k in names}, **{k: bool(getattr(args, k)) for k in given}}


# ------------------------------------------------------------------------------ search
def cmd_search_distributed(args) -> int:
    """`jaxbrach search ... --distributed`: process 0 prints and writes what a one-process
    search would (plus `processes`); the others print one line on stderr."""
    from .search import check_search_args

    check_cluster_args(args)
    check_search_args(args)

    def work(cluster, line):
        from ..searcher.distributed import distributed_search, share
        from .progress import search_bar
        from .search import result_doc, setup_search, write_search_files

        model, gait, guesses, energy, phase, settings = setup_search(args)
        bar = None
        if cluster.is_main and not args.no_progress:
            n = len(share(len(guesses), cluster.process_id, cluster.num_processes))
            bar = line.wrap(search_bar(n))
        res = distributed_search(
            cluster,
            model,
            gait,
            guesses,
            release_deg=args.release,
            settings=settings,
            progress=bar,
        )
        if not cluster.is_main:
            return lambda: status_line(res.line()) or EXIT_OK
        out = result_doc(args, model, gait, res, processes=cluster.num_processes)
        if args.out:
            write_search_files(args, model, gait, res, out, guesses, energy, phase)
        return lambda: _search_output(args, model, gait, res, out)

    return run_on_cluster(args, "search", work)


def _search_output(args, model, gait, res, out) -> int:
    from .search import search_text

    emit(out, args.json, search_text(model, gait, res, out, args.out))
    return EXIT_OK if res.solutions else EXIT_FAILED


# ---------------------------------------------------------------------------- continue
def cmd_continue_distributed(args) -> int:
    """`jaxbrach continue FILE... --distributed`: each process follows the families of its
    share of the files; process 0 prints and writes what one process would."""
    from .continuation import input_files

    check_cluster_args(args)
    check_to_flag(args)
    t0 = time.perf_counter()
    files = input_files(args.files)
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
        from .continuation import load_start

        for f in files:  # every file loaded on every process: a bad one is process 0's too
            load_start(f)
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
    from .continuation import settings_from_args

    settings_from_args(args)
    if args.batched and args.fix_rate:
        raise BadInput("--fix-rate is not available with --batched")


def _continue_share(cluster, line, args, files: list[str]) -> list[dict]:
    """This process's families: {"doc": the family's object, "files": `family_files`}
    each.  Process 0 shows its progress line (and looks at the others after every point)."""
    from .continuation import continue_batched, continue_one, family_files, family_reports

    main = cluster.is_main
    if args.batched and len(files) > 1:
        fams = continue_batched(files, args, announce=main)
    else:
        show = main and not args.no_progress
        check = line.wrap(lambda br: cluster.check(), is_open=lambda br: show)
        fams = []
        for f in files:
            try:
                fams.append(continue_one(f, args, f"{Path(f).name} {args.param}", check, show))
            finally:
                line.open = False  # `continue_one` ended its progress line
    out = []
    for fam in fams:
        cluster.check()
        doc = family_reports(fam, args.strides)
        out.append({"doc": doc, "files": family_files(fam, doc, args)})
    return out


def _continue_output(args, items: list[dict], t0: float, processes: int) -> int:
    """Process 0: write and print every family's result, as one process would."""
    from .continuation import continue_document, write_families

    docs = [it["doc"] for it in items]
    written = write_families([it["files"] for it in items], docs, args)
    for w in written:
        status_line(f"wrote {w}")
    out, text = continue_document(docs, written, t0)
    emit({**out, "processes": processes}, args.json, text, environment=True)
    return EXIT_OK if all(d["ended"] == "reached" for d in docs) else EXIT_FAILED


# ---------------------------------------------------------------------------- simulate
def cmd_simulate_distributed(args) -> int:
    """`jaxbrach simulate FILE --grid ... --distributed`: each process simulates its share
    of the grid points; process 0 prints the JSON and writes the map of one process."""
    from .simulate import check_args

    check_args(args)
    t0 = time.perf_counter()

    def work(cluster, line):
        from ..distributed.cluster import share
        from ..distributed.gather import gather_items, job_digest
        from .simulate import grid_points, head_doc, load_simulated, perturbations_from_args

        model, gait, rates, release, release_deg, start = load_simulated(args)
        base, axes = perturbations_from_args(args, model.n)
        points = grid_points(model, base, axes)
        cluster.agree(job_digest("simulate", _what(args, SIMULATE_ARGS), [args.file]))
        rows = share(len(points), cluster.process_id, cluster.num_processes)
        sims = _simulate_share(cluster, line, args, (model, gait, rates, release), points, rows)
        mine = [{"entry": s.summary(), "ok": bool(s.ok)} for s in sims]
        items = gather_items(cluster, len(points), mine, {})
        if not cluster.is_main:
            done = f"simulated {len(rows)} of {len(points)} grid points"
            return lambda: other_process_line(cluster, done, time.perf_counter() - t0)
        head = head_doc(args, model, gait, rates, release_deg, base, start)
        return lambda: _simulate_output(args, head, axes, points, items, cluster.num_processes)

    return run_on_cluster(args, "grid simulation", work)


def _simulate_share(cluster, line, args, gait_args, points, rows) -> list:
    """This process's grid points simulated (`stability.simulate.simulate_in_batches`: whole
    batches of --batch, the last padded with --strategy vmap); process 0 shows its progress
    line and looks at the others after every stride."""
    from ..stability.simulate import simulate_in_batches
    from .progress import grid_bar

    bar = None
    if cluster.is_main:
        show = grid_bar(not args.no_progress)
        shown = show is not None

        def step(*a):
            if shown:
                show(*a)
            cluster.check()

        bar = line.wrap(step, is_open=lambda *a: shown)
    sims: list = []
    mine = [points[k] for k in rows]
    simulate_in_batches(*gait_args, mine, args.strides, args.batch, bar, sims, args.strategy)
    line.end()
    return sims


def _simulate_output(args, head, axes, points, items, processes: int) -> int:
    """Process 0: the grid's JSON (or table) and --out's stability map, as one process."""
    from ..stability.simulate import grid_doc
    from .simulate import grid_output

    out = grid_doc(head, axes, [it["entry"] for it in items], [it["ok"] for it in items])
    out["processes"] = processes
    return grid_output(args, out, points)


DISTRIBUTED = {
    "search": cmd_search_distributed,
    "continue": cmd_continue_distributed,
    "simulate": cmd_simulate_distributed,
}
"""The command run in place of `args.func` with --distributed (`cli.main`)."""
