"""The `jaxbrach` command line (contract: shared/spec/CLI.md)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Bad input at the CLI edge: exit 2 with a one-line message."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise BadInput(f"{message} (see `{self.prog} --help`)")


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise BadInput(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not vals:
        raise BadInput(f"{what} is empty")
    if not all(math.isfinite(v) for v in vals):
        raise BadInput(f"{what} must be finite numbers, got {text!r}")
    return vals


def _emit(obj: dict, as_json: bool, text: str) -> None:
    if as_json:
        print(json.dumps(obj))
    else:
        print(text)


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------ params
def cmd_params(args) -> int:
    from ._builders import get_model

    model = _model(args.model)
    links = []
    for i, name in enumerate(model.link_names):
        links.append(
            {
                "name": name,
                "length": float(model.lengths[i]),
                "mass": float(model.masses[i]),
                "com": float(model.coms[i]),
                "inertia": float(model.inertias[i]),
            }
        )
    obj = {"model": model.name, "total_mass": float(model.total_mass), "links": links}
    if float(model.shoulder_mass):
        obj["shoulder_mass"] = float(model.shoulder_mass)
    del get_model
    lines = [f"{model.name}: total mass {obj['total_mass']:.15g} kg"]
    lines.append(
        f"  {'link':<20} {'length (m)':>11} {'mass (kg)':>19} {'com (m)':>19} "
        f"{'inertia (kg m^2)':>22}"
    )
    for lk in links:
        lines.append(
            f"  {lk['name']:<20} {lk['length']:>11.6g} {lk['mass']:>19.16g} "
            f"{lk['com']:>19.16g} {lk['inertia']:>22.16g}"
        )
    if "shoulder_mass" in obj:
        lines.append(f"  point mass at the shoulder: {obj['shoulder_mass']:.16g} kg")
    lines.append(
        "  com: from the link's shoulder-side end (the elbow for forearms); "
        "inertia about the link's COM"
    )
    _emit(obj, args.json, "\n".join(lines))
    return EXIT_OK


def _model(name):
    from ._builders import get_model

    try:
        return get_model(name)
    except ValueError as e:
        raise BadInput(str(e)) from None


# ------------------------------------------------------------------- solve
def _fix_rates(items, n) -> dict[int, float]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise BadInput(f"--fix-rate takes I=VALUE (1-based rate index), got {item!r}")
        i, v = item.split("=", 1)
        try:
            idx, val = int(i), float(v)
        except ValueError:
            raise BadInput(f"--fix-rate takes I=VALUE (1-based rate index), got {item!r}") from None
        if not 1 <= idx <= n:
            raise BadInput(f"--fix-rate index {idx} out of range: this model has rates 1..{n}")
        if not math.isfinite(val):
            raise BadInput(f"--fix-rate value must be finite, got {v!r}")
        out[idx - 1] = val
    return out


def _check_gait_args(args):
    if args.gait == "ricochet":
        if args.release is None:
            raise BadInput("the ricochet gait needs --release DEG (release angle, 0 < DEG < 180)")
        if not (math.isfinite(args.release) and 0 < args.release < 180):
            raise BadInput(f"--release must be in (0, 180) degrees, got {args.release}")
    elif args.release is not None:
        raise BadInput("--release applies to --gait ricochet only")
    if args.crossing is not None and args.crossing < 1:
        raise BadInput(f"--crossing must be >= 1, got {args.crossing}")
    if args.crossing is not None and args.gait == "ricochet" and args.crossing != 1:
        raise BadInput("--crossing applies to --gait continuous only")


def _summary(rep: dict) -> str:
    rates = ", ".join(f"{r:.13g}" for r in rep["rates"])
    lines = [
        f"{rep['model']} {rep['gait']}"
        + (f", release {rep['release_deg']:.6g}°" if rep["release_deg"] is not None else "")
        + (f", crossing {rep['crossing']}" if rep.get("crossing") else ""),
        f"  result:       {rep['result']}",
        f"  rates (1/s):  {rates}",
        f"  residual:     {rep['residual']:.3e}   ({rep['iterations']} Newton steps)",
        f"  section time: {rep['section_time']:.12g} s",
    ]
    if rep["converged"]:
        lines += [
            f"  stride:       {rep['stride_length']:.12g} m in {rep['stride_period']:.12g} s",
            f"  energy:       {rep['energy']:.12g} J (relative drift {rep['energy_drift']:.1e})",
            f"  catch speed:  {rep['catch_speed']:.1e} m/s; periodicity error over "
            f"{rep['strides_simulated']} strides {rep['periodicity_error']:.1e}",
        ]
    return "\n".join(lines)


def cmd_solve(args) -> int:
    from ._io import save_solution
    from ._report import solution_report
    from ._shooting import Gait
    from ._solve import solve

    model = _model(args.model)
    _check_gait_args(args)
    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    guess = _floats(args.guess, "--guess")
    if len(guess) != model.n:
        raise BadInput(
            f"{model.name} needs {model.n} rates in --guess ({', '.join(model.link_names)}), "
            f"got {len(guess)}"
        )
    fixed = _fix_rates(args.fix_rate, model.n)
    for i, v in fixed.items():
        guess[i] = v
    gait = Gait(args.gait, crossing=args.crossing or 1)
    try:
        sol = solve(
            model,
            gait,
            guess,
            release_deg=args.release,
            fix_rates=tuple(sorted(fixed)),
            free_release=args.free_release,
        )
    except ValueError as e:
        raise BadInput(str(e)) from None
    rep = solution_report(model, gait, sol, strides=args.strides)
    if args.save:
        save_solution(args.save, model, gait, rep)
        _progress(f"saved {args.save}")
    _emit(rep, args.json, _summary(rep))
    return EXIT_OK if rep["converged"] else EXIT_FAILED


# --------------------------------------------------------------- reproduce
def cmd_reproduce(args) -> int:
    from ._reproduce import format_table, reproduce

    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    t0 = time.perf_counter()
    res = reproduce(args.out, strides=args.strides, progress=_progress, figures=not args.no_figures)
    res["elapsed_s"] = time.perf_counter() - t0
    text = format_table(res)
    if res["files"]:
        text += f"\n\nwrote {len(res['files'])} files to {args.out}"
    text += (
        f"\n{'all gaits reproduced' if res['all_ok'] else 'SOME GAITS FAILED'} "
        f"in {res['elapsed_s']:.1f} s"
    )
    _emit(res, args.json, text)
    return EXIT_OK if res["all_ok"] else EXIT_FAILED


# ------------------------------------------------------------------ search
def _box(text, n):
    pairs = []
    for part in text.split(","):
        try:
            lo, hi = (float(v) for v in part.split(":"))
        except ValueError:
            raise BadInput(
                f"--box takes LO:HI,LO:HI,... (one pair per rate), got {text!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise BadInput(f"--box pairs need finite LO < HI, got {part!r}")
        pairs.append((lo, hi))
    if len(pairs) != n:
        raise BadInput(f"--box needs {n} LO:HI pairs (one per rate), got {len(pairs)}")
    return pairs


def cmd_search(args) -> int:
    import numpy as np

    from ._io import save_solution
    from ._search import (
        SearchSettings,
        _progress_bar,
        box_sample,
        energy_phase_grid,
        mid_swing_kinetic_energy,
        search,
    )
    from ._shooting import Gait

    model = _model(args.model)
    _check_gait_args(args)
    if args.grid < 1:
        raise BadInput(f"--grid must be >= 1, got {args.grid}")
    gait = Gait(args.gait, crossing=args.crossing or 1)
    energy = phase = None
    if args.box:
        guesses = box_sample(_box(args.box, model.n), args.grid, seed=args.seed)
    elif model.n == 2:
        lo_hi = _floats(args.energy, "--energy") if args.energy else [0.5, 30.0]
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
    if args.chunk < 1 or (args.workers is not None and args.workers < 1):
        raise BadInput("--chunk and --workers must be >= 1")
    settings = SearchSettings(strategy=args.strategy, chunk=args.chunk, workers=args.workers)
    bar = None if args.no_progress else _progress_bar(len(guesses))
    res = search(model, gait, guesses, release_deg=args.release, settings=settings, progress=bar)
    out = res.summary()
    out.update(
        {
            "model": model.name,
            "gait": gait.kind,
            "release_deg": args.release,
            "crossing": gait.crossing if not gait.ricochet else None,
            "files": [],
        }
    )
    if args.out:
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
            from . import _plot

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
            from . import _plot
            from ._report import record_from_solution

            items = []
            for k, sol in enumerate(res.solutions[:9]):
                rec = record_from_solution(model, gait, sol, strides=1, samples=33)
                tag = " (gibbon-like)" if sol["gibbon_like"] else ""
                items.append((f"gait {k + 1}{tag}", model, rec))
            out["files"].append(_plot.plot_summary(items, os.path.join(args.out, "gallery.png")))
        path = os.path.join(args.out, "search.json")
        with open(path, "w") as f:
            json.dump(out, f, indent=1)
        out["files"].append(path)
    lines = [
        f"{model.name} {gait.kind}: {out['n_guesses']} guesses, {out['n_converged']} "
        f"converged, {out['n_distinct']} distinct gaits in {out['elapsed_s']:.1f} s "
        f"({out['devices']} device(s) x {out['workers']} worker(s), {out['strategy']})",
        "  codes: " + ", ".join(f"{k} {v}" for k, v in out["codes"].items() if v),
    ]
    for k, s in enumerate(res.solutions):
        rates = ", ".join(f"{r:.10g}" for r in s["rates"])
        tags = ", ".join(
            t
            for t, on in (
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
    if out["files"]:
        lines.append(f"  wrote {len(out['files'])} files to {args.out}")
    _emit(out, args.json, "\n".join(lines))
    return EXIT_OK if res.solutions else EXIT_FAILED


# ------------------------------------------------------------ plot/animate
def _record_from_file(path, strides, samples=65):
    from ._io import load_solution
    from ._report import record_from_solution

    try:
        model, gait, doc = load_solution(path)
        return model, gait, doc, record_from_solution(model, gait, doc, strides, samples)
    except ValueError as e:
        raise BadInput(str(e)) from None


def cmd_plot(args) -> int:
    from . import _plot

    if not args.out.lower().endswith(".png"):
        raise BadInput(f"--out must be a .png file, got {args.out!r}")
    model, gait, doc, rec = _record_from_file(args.file, strides=1)
    title = f"{model.name} {gait.kind}" + (
        f", release {doc['release_deg']:.4g}°" if doc.get("release_deg") else ""
    )
    files = [_plot.plot_snapshots(model, rec, args.out, title=title)]
    hand = args.hand or args.out[:-4] + "-hand.png"
    files.append(_plot.plot_hand_distance(model, rec, hand))
    for f in files:
        _progress(f"wrote {f}")
    return EXIT_OK


def cmd_animate(args) -> int:
    from . import _plot

    ext = os.path.splitext(args.out)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise BadInput(f"--out must end in .gif or .mp4, got {args.out!r}")
    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    model, gait, doc, rec = _record_from_file(args.file, strides=args.strides)
    try:
        out = _plot.animate(model, rec, args.out, fps=args.fps)
    except RuntimeError as e:  # MP4 without imageio-ffmpeg
        raise BadInput(str(e)) from None
    _progress(f"wrote {out}")
    return EXIT_OK


# ------------------------------------------------------------------ parser
def _add_gait_args(sp) -> None:
    """MODEL, --gait, --release, --crossing: shared by the commands that solve gaits."""
    from ._builders import MODELS
    from ._shooting import GAITS

    sp.add_argument("model", metavar="MODEL", help="one of: " + ", ".join(MODELS))
    sp.add_argument("--gait", required=True, choices=GAITS)
    sp.add_argument(
        "--release",
        type=float,
        metavar="DEG",
        help="ricochet release angle theta_rel (degrees), held fixed",
    )
    sp.add_argument(
        "--crossing",
        type=int,
        metavar="K",
        help="continuous contact: section at the K-th crossing (default 1)",
    )


def build_parser() -> argparse.ArgumentParser:
    from ._builders import MODELS
    from ._shooting import GAITS

    p = _Parser(
        prog="jaxbrach",
        description="Find collisionless periodic brachiation gaits of planar ape models "
        "(JAX differentiable shooting). Angles on the command line are in degrees, "
        "everything else SI.",
        epilog="Models: " + ", ".join(MODELS) + ". Gaits: " + ", ".join(GAITS) + ". "
        "Start with `jaxbrach reproduce`.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    sp = sub.add_parser(
        "params",
        help="print a model's derived parameters",
        description="Print the derived link parameters of a model.",
    )
    sp.add_argument("model", metavar="MODEL", help="one of: " + ", ".join(MODELS))
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_params)

    sp = sub.add_parser(
        "solve",
        help="solve one gait by Newton from a guess of the mid-swing rates",
        description="Newton on the symmetry conditions from a guess of the rates at the "
        "symmetric mid-swing state (all angles 0). Exit 0 converged, 1 not converged, "
        "2 bad input.",
    )
    _add_gait_args(sp)
    sp.add_argument(
        "--guess",
        required=True,
        metavar="R1,R2,...",
        help="initial rates (1/s), one per link, MODELS.md order",
    )
    sp.add_argument(
        "--free-release",
        action="store_true",
        help="solve for the release angle too (fix a rate instead)",
    )
    sp.add_argument(
        "--fix-rate",
        action="append",
        metavar="I=VALUE",
        help="hold rate I (1-based) at VALUE; repeatable",
    )
    sp.add_argument(
        "--strides", type=int, default=3, help="strides simulated for verification (default 3)"
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--save", metavar="FILE", help="write a solution file (JSON)")
    sp.set_defaults(func=cmd_solve)

    sp = sub.add_parser(
        "reproduce",
        help="solve every published gait and compare (the main job)",
        description="Solve every published gait of MODELS.md from 3-significant-digit "
        "guesses; print published vs. found rates; write solution files and figures.",
    )
    sp.add_argument(
        "--out", metavar="DIR", default=None, help="directory for solution files and figures"
    )
    sp.add_argument("--strides", type=int, default=3, help="strides simulated per gait")
    sp.add_argument("--no-figures", action="store_true", help="skip figures/animation")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_reproduce)

    sp = sub.add_parser(
        "search",
        help="Newton from a grid of guesses at once, deduplicated and classified",
        description="Batched Newton from many guesses (the published energy x phase grid for "
        "two-rate models, or a low-discrepancy sample of a box of rates), deduplicated "
        "(mirror images merged), polished and classified.",
    )
    _add_gait_args(sp)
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
    sp.add_argument("--no-figures", action="store_true", help="skip the map figure")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_search)

    sp = sub.add_parser(
        "plot",
        help="stick-figure snapshots and hand-distance/energy figure",
        description="Snapshots of one stride from a solution file (--save), "
        "plus the swing hand's distance to its next hold and the energies.",
    )
    sp.add_argument("file", metavar="FILE", help="solution file written by --save")
    sp.add_argument("--out", required=True, metavar="PNG", help="snapshot figure (.png)")
    sp.add_argument(
        "--hand", metavar="PNG", help="hand-distance/energy figure (default: OUT with -hand.png)"
    )
    sp.set_defaults(func=cmd_plot)

    sp = sub.add_parser(
        "animate",
        help="animate several strides (GIF or MP4)",
        description="Animate a solution file over several strides, the camera following the ape.",
    )
    sp.add_argument("file", metavar="FILE", help="solution file written by --save")
    sp.add_argument("--out", required=True, metavar="GIF|MP4")
    sp.add_argument("--strides", type=int, default=3, help="strides to animate (default 3)")
    sp.add_argument("--fps", type=int, default=25, help="frames per second (default 25)")
    sp.set_defaults(func=cmd_animate)
    return p


def _fix_negative_values(argv: list[str]) -> list[str]:
    """Let `--guess -1.5,2` work (argparse would read `-1.5,2` as an option)."""
    out, i = [], 0
    value_opts = {"--guess", "--energy", "--box", "--fix-rate", "--release", "--to"}
    while i < len(argv):
        a = argv[i]
        if (
            a in value_opts
            and i + 1 < len(argv)
            and argv[i + 1].startswith("-")
            and len(argv[i + 1]) > 1
            and (argv[i + 1][1].isdigit() or argv[i + 1][1] == ".")
        ):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = _fix_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_BAD_INPUT
        from ._cache import enable_compilation_cache

        enable_compilation_cache()
        return args.func(args)
    except BadInput as e:
        print(f"jaxbrach: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("jaxbrach: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `jaxbrach ... | head`: the reader left; not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK


def entry() -> None:
    """The `jaxbrach` console script: `main`, then exit without tearing the interpreter down.

    A process that has used JAX spends ~0.3-0.5 s after its last line destroying the XLA
    client and its thread pools; every file we write is closed by then, so the script
    flushes its streams and leaves at once (`main` itself returns normally, for callers
    and tests that run it in process)."""
    rc = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(rc)


if __name__ == "__main__":
    entry()
