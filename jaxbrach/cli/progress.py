"""The commands' progress on stderr: one line, rewritten in place (`\\r`), for a search's
guesses, a continuation's branch, a homotopy's legs and a simulation's strides or grid
points; `ProgressLine` knows whether a line is left open (so that a message after a
failure starts a line of its own).  Each `*_bar` returns the callback its computation
takes (`progress=`, `on_point=`), or None when progress is not shown."""

from __future__ import annotations

import math
import sys
import time

BAR_WIDTH = 30  # characters of the search's bar


def rewrite(text: str, stream=None) -> None:
    """Write `text` over the current stderr line (`\\r`, no newline) and flush."""
    stream = sys.stderr if stream is None else stream
    stream.write("\r" + text)
    stream.flush()


def search_bar(total: int, stream=sys.stderr):
    """The search's bar: guesses done of `total`, converged, distinct, guesses/s."""
    t0 = time.perf_counter()

    def show(done, total_, n_conv, n_distinct=None):
        dt = time.perf_counter() - t0
        rate = done / dt if dt > 0 else 0.0
        frac = done / max(total_, 1)
        filled = int(BAR_WIDTH * frac)
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        dist = "" if n_distinct is None else f", {n_distinct} distinct"
        rewrite(
            f"[{bar}] {done}/{total_} guesses, {n_conv} converged{dist}, {rate:.0f} guesses/s ",
            stream,
        )
        if done >= total_:
            stream.write("\n")
            stream.flush()

    return show


def branch_line(label: str, br) -> None:
    """One progress line on stderr (overwritten in place): the branch's last point."""
    p = br.points[-1]
    val = math.degrees(p.param) if br.problem.unknowns[-1] == "release" else p.param
    rewrite(
        f"{label}: param {val:.6g}  ds {p.ds:.3g}  points {len(br.points)}  "
        f"folds {len(br.folds)}  branch points {len(br.branch_points)}   "
    )


def branch_bar(enabled: bool, label: str):
    """A continuation: the branch's last point (`branch_line`)."""
    return (lambda br: branch_line(label, br)) if enabled else None


def homotopy_bar(enabled: bool):
    """A homotopy: the leg and its branch's last point."""
    return (lambda leg, br: branch_line(f"homotopy {leg}", br)) if enabled else None


def stride_bar(enabled: bool):
    """`simulate`: strides done."""

    def show(k, n):
        rewrite(f"simulate: stride {k}/{n}   ")

    return show if enabled else None


def grid_bar(enabled: bool):
    """`simulate --grid`: grid points and strides done."""
    t0 = time.perf_counter()

    def show(points, total, stride, strides):
        rewrite(
            f"simulate grid: points {points}/{total}, stride {stride}/{strides}, "
            f"{time.perf_counter() - t0:.0f} s   "
        )

    return show if enabled else None


class ProgressLine:
    """Whether a progress line (\\r) is left open on stderr, and `end` that ends it (so that
    a message after a failure starts a line of its own)."""

    def __init__(self):
        self.open = False

    def wrap(self, show, is_open=None):
        """`show(*a)`, the line marked open after it while `is_open(*a)` (default: while
        a[0] < a[1], done < total)."""

        def bar(*a):
            show(*a)
            self.open = a[0] < a[1] if is_open is None else is_open(*a)

        return bar

    def end(self) -> None:
        if self.open:
            sys.stderr.write("\n")
            self.open = False
