"""`jaxbrach reproduce`: the main job."""

from __future__ import annotations

import time

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    emit,
    status_line,
)


def _only(items) -> tuple[str, ...] | None:
    """The models of --only (repeatable, or comma-separated), checked; None: every one."""
    if not items:
        return None
    from ..reproduce.published import PUBLISHED

    names = tuple(n.strip() for item in items for n in item.split(",") if n.strip())
    models = list(dict.fromkeys(pub.model for pub in PUBLISHED))
    for name in names:
        if name not in models:
            raise BadInput(f"--only: no published gait of {name!r}; models: {', '.join(models)}")
    return names


def cmd_reproduce(args) -> int:
    from ..reproduce.run import format_table, reproduce

    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    only = _only(args.only)
    t0 = time.perf_counter()
    res = reproduce(
        args.out,
        strides=args.strides,
        progress=status_line,
        figures=not args.no_figures,
        by_homotopy=not args.no_homotopy,
        only=only,
    )
    res["elapsed_s"] = time.perf_counter() - t0
    text = format_table(res)
    if res["files"]:
        text += f"\n\nwrote {len(res['files'])} files to {args.out}"
    text += (
        f"\n{'all gaits reproduced' if res['all_ok'] else 'SOME GAITS FAILED'} "
        f"in {res['elapsed_s']:.1f} s"
    )
    emit(res, args.json, text, environment=True)
    return EXIT_OK if res["all_ok"] else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach reproduce`."""

    sp = sub.add_parser(
        "reproduce",
        help="solve every published gait and compare (the main job)",
        description="Solve every published gait (docs/published-gaits.md) from 3-significant-digit "
        "guesses; print published vs. found rates; write solution files and figures.",
    )
    sp.add_argument(
        "--out", metavar="DIR", default=None, help="directory for solution files and figures"
    )
    sp.add_argument("--strides", type=int, default=3, help="strides simulated per gait")
    sp.add_argument("--no-figures", action="store_true", help="skip figures/animation")
    sp.add_argument(
        "--no-homotopy",
        action="store_true",
        help="skip the gaits reached by homotopy from a two-link gait (~2 min)",
    )
    sp.add_argument(
        "--only",
        action="append",
        metavar="MODEL",
        help="only the gaits of MODEL (repeatable or comma-separated; the homotopy gaits "
        "run when it names three-link or five-link)",
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_reproduce)
