"""`jaxbrach search`: Newton from many guesses."""

from __future__ import annotations

import os

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    add_gait_args,
    build_model,
    check_gait_args,
    emit,
    parse_box,
    parse_floats,
    status_line,
)

EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM: the partial result saved (128 + SIGINT)
SEARCH_FORMAT = "jaxbrach-search/1"  # search.json and `search --json`


MAX_GRID = 50_000_000  # guesses held in memory at once: ~40 x n_p bytes each
BIG_GRID = 2_000_000  # beyond this a CPU search runs for hours: say so up front
# measured on 2 CPU cores (README, benchmarks): seconds per guess, by unknowns
SECONDS_PER_GUESS = {2: 0.5e-3, 3: 5e-3, 4: 5e-3, 5: 23e-3, 6: 23e-3}


def _check_grid_size(n: int, n_p: int) -> None:
    """Refuse a grid that would exhaust memory; warn, with an estimate, of one that would
    run for hours on the CPU."""
    import jax

    gb = n * n_p * 8 * 40 / 1e9  # guesses, results, codes and the chunks' copies
    if n > MAX_GRID:
        raise BadInput(
            f"--grid {n}: ~{gb:.0f} GB of guesses and results in memory at once; "
            f"search at most {MAX_GRID:,} guesses per run (split the --energy or --box range)"
        )
    if n > BIG_GRID and jax.default_backend() == "cpu":
        hours = n * SECONDS_PER_GUESS.get(n_p, 23e-3) / 3600
        status_line(
            f"note: --grid {n:,} on the CPU: roughly {hours:.1f} h at the measured rate; "
            "a GPU is faster; try a smaller grid first"
        )


def _search_guesses(args, model):
    """The guesses of `args` (box sample or energy x phase grid): (guesses, energy, phase)."""
    from ..searcher import box_sample, energy_phase_grid

    energy = phase = None
    if args.box:
        guesses = box_sample(parse_box(args.box, model.n), args.grid, seed=args.seed)
    elif model.n == 2:
        lo_hi = parse_floats(args.energy, "--energy") if args.energy else [0.5, 30.0]
        if len(lo_hi) != 2 or not 0 < lo_hi[0] < lo_hi[1]:
            raise BadInput(f"--energy takes LO,HI with 0 < LO < HI, got {args.energy!r}")
        guesses, energy, phase = energy_phase_grid(model, args.grid, tuple(lo_hi))
    else:
        raise BadInput(
            f"{model.name} has {model.n} rates: the energy x phase grid is for two-rate models; "
            "give --box LO:HI,... (one pair per rate)"
        )
    if args.energy and args.box:
        raise BadInput("give either --energy (grid) or --box (sample), not both")
    return guesses, energy, phase


def write_search_files(args, model, gait, res, out, guesses, energy, phase) -> None:
    """Write the solution files, map, gallery and search.json to args.out, listed in out."""
    import numpy as np

    from ..files.solution import save_solution
    from ..searcher import mid_swing_kinetic_energy

    os.makedirs(args.out, exist_ok=True)
    for k, s in enumerate(res.solutions):
        rep = dict(s, model=model.name, gait=gait.kind, converged=True)
        out["files"].append(
            save_solution(os.path.join(args.out, f"solution-{k + 1}.json"), model, gait, rep)
        )
    if energy is None:
        energy = mid_swing_kinetic_energy(model, guesses)
        phase = np.arctan2(guesses[:, 0], guesses[:, 1]) if model.n == 2 else None
    if phase is not None and not args.no_figures:
        from .. import viz as _plot

        out["files"].append(
            _plot.plot_search_map(
                energy,
                phase,
                res.labels,
                res.batch.code,
                os.path.join(args.out, "map.png"),
                solutions=res.solutions,
                title=f"{model.name} {gait.kind}: {len(guesses)} guesses",
            )
        )
    if res.solutions and not args.no_figures:
        from .figures import write_search_gallery

        out["files"].append(write_search_gallery(model, gait, res.solutions, args.out))
    path = os.path.join(args.out, "search.json")
    from ..files.atomic import write_json_atomic
    from ..files.solution import json_ready

    write_json_atomic(path, json_ready(out), indent=1)
    out["files"].append(path)


def _solution_lines(solutions) -> list[str]:
    """One readable line per distinct gait."""
    lines = []
    for k, s in enumerate(solutions):
        rates = ", ".join(f"{r:.10g}" for r in s["rates"])
        tags = ", ".join(
            t
            for t, on in (
                ("NOT A VALID GAIT: " + "; ".join(s["violations"]), not s["verified"]),
                ("gibbon-like", s["gibbon_like"]),
                ("over the top", s["over_the_top"]),
                ("no progress", not s["forward"]),
            )
            if on
        )
        lines.append(
            f"  {k + 1:>3}. [{rates}]  L = {s['stride_length']:.4f} m, "
            f"T = {s['stride_period']:.4f} s, E = {s['energy']:.4g} J, "
            f"{s['count']} guess{'es' if s['count'] != 1 else ''}" + (f"  ({tags})" if tags else "")
        )
    return lines


def search_text(model, gait, res, out, folder) -> str:
    """The human-readable report of a search: totals, codes, one line per distinct gait."""
    n_proc = out.get("processes", 1)
    processes = f"{n_proc} processes, " if n_proc > 1 else ""
    lines = [
        f"{model.name} {gait.kind}: {out['n_guesses']} guesses, {out['n_converged']} "
        f"converged, {out['n_distinct']} distinct roots "
        f"({out.get('n_verified', out['n_distinct'])} verified gaits) in {out['elapsed_s']:.1f} s "
        f"({processes}{out['devices']} device(s) x {out['workers']} worker(s), "
        f"{out['strategy']})",
        "  codes: " + ", ".join(f"{k} {v}" for k, v in out["codes"].items() if v),
    ]
    lines += _solution_lines(res.solutions)
    if out["files"]:
        lines.append(f"  wrote {len(out['files'])} files to {folder}")
    return "\n".join(lines)


def _definition(args, model, gait, guesses, settings) -> dict:
    """What makes a search the same search (checked by --resume), in a fixed order."""
    import hashlib

    import numpy as np

    from ..searcher.layout import search_devices

    devices = search_devices(None)
    box = parse_box(args.box, model.n) if args.box else None
    energy = (
        None if box else (parse_floats(args.energy, "--energy") if args.energy else [0.5, 30.0])
    )
    return {
        "model": model.name,
        "parameters": model.parameters(),
        "gait": gait.kind,
        "crossing": gait.crossing if not gait.ricochet else None,
        "release_deg": args.release,
        "grid": args.grid,
        "energy": energy,
        "box": box,
        "seed": args.seed if box else None,
        "strategy": settings.resolved_strategy(devices[0].platform),
        "chunk_rows": settings.chunk * len(devices),  # chunk i: rows i * chunk_rows onwards
        "guesses_sha256": hashlib.sha256(np.ascontiguousarray(guesses, float)).hexdigest(),
    }


def _interrupted(args, model, gait, guesses, store, settings, t0) -> int:
    """Ctrl-C or SIGTERM: polish what the finished chunks found (a second interrupt skips
    the polish: the raw chunks are on disk and --resume polishes everything), write
    search.json marked partial, print one line on stderr, exit 130."""
    import math
    import time

    from ..searcher.run import finish_search
    from .environment import environment

    store.rescan()  # a chunk saved just as the interrupt came
    rows = store.definition["chunk_rows"]
    n_chunks, finished = math.ceil(len(guesses) / rows), sorted(store.finished)
    out = {
        "format": SEARCH_FORMAT,
        "partial": True,
        "model": model.name,
        "gait": gait.kind,
        "release_deg": args.release,
        "crossing": gait.crossing if not gait.ricochet else None,
        "n_guesses": len(guesses),
        "n_chunks": n_chunks,
        "finished_chunks": finished,
        "n_searched": 0,
        "n_converged": 0,
        "n_distinct": 0,
        "polished": False,
        "solutions": [],
    }
    if finished:
        try:
            meta = dict(devices=rows // settings.chunk, strategy=store.definition["strategy"])
            sub, batch = store.batch_result(guesses, rows, **meta, compile_s=0.0, elapsed_s=0.0)
            res = finish_search(
                model, gait, sub, batch, release_deg=args.release, settings=settings
            )
            summary = res.summary()
            out.update({k: summary[k] for k in ("n_converged", "n_distinct", "codes", "solutions")})
            out.update(n_searched=len(sub), polished=True)
        except KeyboardInterrupt:  # a second interrupt: save the record without the polish
            status_line("jaxbrach: interrupted again: saving without the polish")
    out.update(elapsed_s=time.perf_counter() - t0, definition=store.definition, files=[])
    out["environment"] = environment()
    saved = "nothing saved (no --out DIR)"
    if args.out:
        from ..files.atomic import write_json_atomic
        from ..files.solution import json_ready

        path = write_json_atomic(os.path.join(args.out, "search.json"), json_ready(out), indent=1)
        out["files"].append(path)
        saved = f"wrote {path} (partial); rerun the same command with --resume to finish it"
    text = f"{model.name} {gait.kind}: partial search, {out['n_searched']} guesses searched"
    emit(out, args.json, "\n".join([text, *_solution_lines(out["solutions"])]))
    status_line(
        f"jaxbrach: interrupted: {len(finished)}/{n_chunks} chunks ({out['n_searched']}/"
        f"{len(guesses)} guesses) done, {out['n_distinct']} distinct gaits so far; {saved}"
    )
    return EXIT_INTERRUPTED


def setup_search(args):
    """The search `args` ask for, checked: (model, gait, guesses, energy, phase, settings)."""
    from ..gait.gaits import Gait
    from ..searcher import SearchSettings

    model = build_model(args.model, args.set)
    check_gait_args(args)
    _check_grid_size(args.grid, model.n + int(args.gait == "ricochet"))
    gait = Gait(args.gait, crossing=args.crossing or 1)
    guesses, energy, phase = _search_guesses(args, model)
    settings = SearchSettings(strategy=args.strategy, chunk=args.chunk, workers=args.workers)
    return model, gait, guesses, energy, phase, settings


def check_search_args(args) -> None:
    """The checks of `args` that need no JAX (a distributed search makes them before it
    joins the cluster)."""
    if args.grid < 1:
        raise BadInput(f"--grid must be >= 1, got {args.grid}")
    if args.resume and not args.out:
        raise BadInput("--resume needs --out DIR: the folder of the interrupted search")
    if args.chunk < 1 or (args.workers is not None and args.workers < 1):
        raise BadInput("--chunk and --workers must be >= 1")


def result_doc(args, model, gait, res, processes: int = 1) -> dict:
    """The search's JSON document (search.json, `--json`), files still to be listed:
    `devices` counts those of every process (`processes`; docs/json.md, "search")."""
    from .environment import environment

    out = {}
    for key, value in res.summary().items():
        out[key] = value
        if key == "devices":
            out["processes"] = processes
    out.update(
        {
            "partial": False,
            "model": model.name,
            "gait": gait.kind,
            "release_deg": args.release,
            "crossing": gait.crossing if not gait.ricochet else None,
            "files": [],
        }
    )
    return {"format": SEARCH_FORMAT, **out, "environment": environment()}


def cmd_search(args) -> int:
    import time

    from ..infra.interrupt import interrupts_raised
    from ..searcher import search
    from ..searcher.progress import ResumeError, SearchProgress
    from .cluster import check_cluster_args
    from .progress import search_bar

    check_cluster_args(args)
    check_search_args(args)
    t0 = time.perf_counter()
    model, gait, guesses, energy, phase, settings = setup_search(args)
    definition = _definition(args, model, gait, guesses, settings)
    try:
        store = SearchProgress(args.out, definition, resume=args.resume)
        done = store.done()
    except ResumeError as e:
        raise BadInput(str(e)) from None
    bar = None if args.no_progress else search_bar(len(guesses))
    with interrupts_raised():
        try:
            res = search(
                model,
                gait,
                guesses,
                release_deg=args.release,
                settings=settings,
                progress=bar,
                done=done,
                on_chunk=store.add,
            )
        except KeyboardInterrupt:
            return _interrupted(args, model, gait, guesses, store, settings, t0)
        del done
        out = result_doc(args, model, gait, res)
        if args.out:
            write_search_files(args, model, gait, res, out, guesses, energy, phase)
            store.clear()
    emit(out, args.json, search_text(model, gait, res, out, args.out))
    return EXIT_OK if res.solutions else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach search`."""

    sp = sub.add_parser(
        "search",
        help="Newton from a grid of guesses at once, deduplicated and classified",
        description="Batched Newton from many guesses (the published energy x phase grid for "
        "two-rate models, or a low-discrepancy sample of a box of rates), deduplicated "
        "(mirror images merged), polished and classified.",
    )
    add_gait_args(sp)
    sp.add_argument(
        "--grid", type=int, default=2000, metavar="N", help="total number of guesses (default 2000)"
    )
    sp.add_argument(
        "--energy",
        metavar="LO,HI",
        help="kinetic energy range at mid-swing (J) of the grid (default 0.5,30)",
    )
    sp.add_argument("--box", metavar="LO:HI,...", help="sample this box of rates instead")
    sp.add_argument("--seed", type=int, default=0, help="seed of the box sample")
    sp.add_argument(
        "--strategy",
        choices=("auto", "map", "vmap"),
        default="auto",
        help="per-guess loops (map, CPU default) or lock-step (vmap, GPU default)",
    )
    sp.add_argument("--chunk", type=int, default=256, help="guesses per device per compiled call")
    sp.add_argument(
        "--workers",
        type=int,
        metavar="W",
        help="batch calls at once, a thread each (default: on CPU cores / devices, else 1)",
    )
    sp.add_argument("--out", metavar="DIR", help="write solution files, search.json, map.png")
    sp.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted search in --out DIR (Ctrl-C or SIGTERM saves its "
        "finished chunks there, and search.json marked partial, then exits 130): give the "
        "same arguments plus --resume; the finished chunks are not rerun, and the result "
        "is that of an uninterrupted search",
    )
    sp.add_argument("--no-figures", action="store_true", help="skip the map figure")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    from .cluster import add_cluster_args

    add_cluster_args(sp)
    sp.set_defaults(func=cmd_search)
