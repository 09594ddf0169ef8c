"""A gallery of gaits ranked by gibbon-likeness: one snapshot panel per gait, best score
first, each with its gibbon criteria written under it (`judge.gibbon`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .figures import draw_snapshots, legend_line
from .poses import C_CATCH, C_FLIGHT, C_MID, C_RELEASE, C_SWING, new_figure, save_figure

C_PASS = "0.25"
C_FAIL = "tab:red"
LINE_H = 0.14  # inches per line of criteria text
PANEL_W, PANEL_H = 5.0, 3.0  # inches: one gait's snapshot panel


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float) and math.isfinite(value) and abs(value) < 1e-3:
        return "0" if abs(value) < 1e-12 else f"{value:.1e}"  # round-off is 0
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def criteria_lines(judged: dict) -> list[tuple[str, bool]]:
    """The criteria of a judged gait as text lines, each with whether it passed: the
    verdict first, then one line per applicable criterion (value and limit).

    Arguments:
        judged: a dict with `gibbon_like`, `gibbon_score` and `gibbon_criteria` (a search
            solution or solve report), or `gibbon_likeness` output (`score`, `criteria`).

    Returns:
        [(text, passed), ...].
    """
    score = judged.get("gibbon_score", judged.get("score"))
    criteria = judged.get("gibbon_criteria", judged.get("criteria")) or {}
    like = bool(judged.get("gibbon_like"))
    head = f"{'gibbon-like' if like else 'not gibbon-like'}, score {_fmt(score)}"
    out = [(head, like)]
    for name, c in criteria.items():
        if not c.get("applies", True):
            continue
        mark = "ok " if c["passed"] else "NO "
        out.append((f"{mark}{name} {_fmt(c['value'])} ({c['limit']})", bool(c["passed"])))
    return out


def _write_criteria(ax, lines: list[tuple[str, bool]]) -> None:
    """The verdict, then the criteria in two columns, on a blank axes under the panel."""
    ax.set_axis_off()
    step = 1.0 / max(len(lines) // 2 + 2, 1)
    head, ok = lines[0]
    ax.text(
        0.0,
        1.0,
        head,
        transform=ax.transAxes,
        fontsize=8,
        fontweight="bold",
        color=C_PASS if ok else C_FAIL,
        va="top",
    )
    rest = lines[1:]
    half = (len(rest) + 1) // 2
    for col, chunk in enumerate((rest[:half], rest[half:])):
        for row, (text, passed) in enumerate(chunk):
            ax.text(
                0.5 * col,
                1.0 - step * (row + 1.3),
                text,
                transform=ax.transAxes,
                fontsize=6.6,
                family="monospace",
                va="top",
                color=C_PASS if passed else C_FAIL,
            )


def ranked(entries: Sequence[tuple]) -> list[tuple]:
    """The gallery's order: (label, model, rec, judged) entries by gibbon score, best first
    (stable: equal scores keep their order).

    Arguments:
        entries: as for `plot_gallery`.

    Returns:
        The entries, sorted.
    """

    def score(e) -> float:
        value = e[3].get("gibbon_score", e[3].get("score"))
        return -(float(value) if value is not None else 0.0)

    return sorted(entries, key=score)


def plot_gallery(entries: Sequence[tuple], out_path, *, ncols: int | None = None, title=None):
    """A PNG of gaits sorted by gibbon score (best first), their criteria under each.

    Arguments:
        entries: (label, model, rec, judged) per gait: a title, the model, a `StrideRecord`
            of the gait and its judgement (a search solution dict or solve report with
            `gibbon_like`, `gibbon_score`, `gibbon_criteria`).
        out_path: the PNG to write.
        ncols: panels per row (default: up to 3).
        title: a title for the page.

    Returns:
        The path written.

    Raises:
        ValueError: if there are no entries.
    """
    entries = ranked(entries)
    if not entries:
        raise ValueError("plot_gallery needs at least one (label, model, rec, judged) entry")
    n = len(entries)
    ncols = ncols or min(n, 3)
    nrows = int(np.ceil(n / ncols))
    n_lines = max(len(criteria_lines(e[3])) for e in entries)
    text_h = LINE_H * (n_lines // 2 + 2)
    fig = new_figure(PANEL_W * ncols, (PANEL_H + text_h) * nrows + 0.8)
    grid = fig.add_gridspec(2 * nrows, ncols, height_ratios=[PANEL_H, text_h] * nrows)
    for rank, (label, model, rec, judged) in enumerate(entries):
        r, c = divmod(rank, ncols)
        ax = fig.add_subplot(grid[2 * r, c])
        draw_snapshots(ax, model, rec, n_swing=6, n_flight=4, lw=1.8, legend=False, margin=0.08)
        ax.set_title(
            f"#{rank + 1}  {label}\nT = {rec.stride_period:.3f} s, L = {rec.stride_length:.3f} m",
            fontsize=9,
        )
        ax.tick_params(labelsize=7)
        _write_criteria(fig.add_subplot(grid[2 * r + 1, c]), criteria_lines(judged))
    handles = [
        legend_line(C_MID, "mid-swing (t = 0, T)"),
        legend_line(C_RELEASE, "release"),
        legend_line(C_CATCH, "catch"),
        legend_line(C_SWING, "swing"),
        legend_line(C_FLIGHT, "flight"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.8 / fig.get_figheight(), 1, 0.97 if title else 1))
    return save_figure(fig, out_path)
