"""`jaxbrach plot` and `jaxbrach animate`."""

from __future__ import annotations

import os

from .common import (
    EXIT_OK,
    BadInput,
    solve_hint,
    status_line,
)


def _record_from_file(path, strides, samples=65):
    from ..files.solution import load_solution
    from ..judge.report import record_from_solution
    from ..stride.simulation import NotAGait

    try:
        model, gait, doc = load_solution(path)
        return model, gait, doc, record_from_solution(model, gait, doc, strides, samples)
    except NotAGait as e:
        release_deg = float(doc["release_deg"]) if gait.ricochet else None
        hint = solve_hint(model, gait, doc["rates"], release_deg)
        raise BadInput(f"{path}: {e.what}; {hint}") from None
    except ValueError as e:
        raise BadInput(str(e)) from None


GALLERY_GAITS = 9  # gaits drawn in a search's gallery.png (the best scores)


def write_search_gallery(model, gait, solutions, out_dir, *, max_gaits: int = GALLERY_GAITS):
    """`gallery.png` of a search in `out_dir`: its distinct gaits sorted by gibbon score
    (best first, at most `max_gaits`), each with its gibbon criteria under it; the labels
    are the solution files' numbers ("gait 3" is solution-3.json).  Returns the path."""
    from .. import viz as _plot
    from ..judge.report import record_from_solution

    ranked = sorted(range(len(solutions)), key=lambda k: -(solutions[k].get("gibbon_score") or 0))
    entries = []
    for k in ranked[:max_gaits]:
        rec = record_from_solution(model, gait, solutions[k], strides=1, samples=33)
        entries.append((f"gait {k + 1}", model, rec, solutions[k]))
    title = f"{model.name} {gait.kind}: {len(solutions)} gaits by gibbon score"
    if len(solutions) > max_gaits:
        title += f" (best {max_gaits} shown)"
    return _plot.plot_gallery(entries, os.path.join(out_dir, "gallery.png"), title=title)


def cmd_plot(args) -> int:
    from .. import viz as _plot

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
        status_line(f"wrote {f}")
    return EXIT_OK


def cmd_animate(args) -> int:
    from .. import viz as _plot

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
    status_line(f"wrote {out}")
    return EXIT_OK


def add_parser(sub) -> None:
    """Register `jaxbrach figures`."""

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
