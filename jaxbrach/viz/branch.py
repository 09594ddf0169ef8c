"""Pictures of gait families: one branch (parameter against the rates and the stride
length, folds and branch points marked) and the atlas of many families."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .poses import new_figure, save_figure


def _label(doc: dict) -> str:
    unit = " (deg)" if doc["param_name"] == "release" else ""
    return f"{doc['param_name']}{unit}"


def _mark_specials(ax, doc: dict, y_of) -> None:
    for f in doc["folds"]:
        ax.plot(f["param"], y_of(f), "x", color="crimson", ms=9, mew=2, zorder=5)
    for b in doc["branch_points"]:
        ax.plot(b["param"], y_of(b), "D", color="darkorange", ms=7, zorder=5)
    if doc.get("end_gait") and doc["branch"]:
        last = doc["branch"][-1]
        ax.plot(last["param"], y_of(last), "o", mfc="none", color="k", ms=9, zorder=5)


def _legend(ax) -> None:
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], marker="x", ls="", color="crimson", mew=2, label="fold"),
        Line2D([], [], marker="D", ls="", color="darkorange", label="branch point"),
        Line2D([], [], marker="o", ls="", mfc="none", color="k", label="zero-flight end"),
    ]
    ax.legend(handles=handles, loc="best", fontsize=8)


def plot_branch(doc: dict, out_path) -> str:
    """branch.png of a `continue` result: the parameter against every rate (left) and
    against the stride length (right); folds, branch points and a zero-flight end marked.

    Arguments:
        doc: a family object (`jaxbrach continue --json`, or one of its `families`).
        out_path: the PNG file to write.

    Returns:
        The file written.
    """
    pts = doc["branch"]
    p = np.asarray([q["param"] for q in pts])
    rates = np.asarray([q["rates"] for q in pts])
    fig = new_figure(10, 4)
    ax1, ax2 = fig.subplots(1, 2)
    for i in range(rates.shape[1]):
        ax1.plot(p, rates[:, i], ".-", ms=3, lw=1, label=f"rate {i + 1}")
        _mark_specials(ax1, doc, lambda q, i=i: q["rates"][i])
    ax1.set_xlabel(_label(doc))
    ax1.set_ylabel("mid-swing rate (1/s)")
    ax1.legend(loc="best", fontsize=8)
    ax2.plot(p, [q["stride_length"] for q in pts], ".-", ms=3, lw=1, color="k")
    _mark_specials(ax2, doc, lambda q: q["stride_length"])
    ax2.set_xlabel(_label(doc))
    ax2.set_ylabel("stride length (m)")
    _legend(ax2)
    fig.suptitle(
        f"{doc['model']} {doc['gait']} family in {doc['param_name']} ({doc['ended']})", fontsize=10
    )
    return save_figure(fig, out_path)


def plot_atlas(docs: Sequence[dict], out_path, rate: int = 0) -> str:
    """atlas.png: one curve per family, the parameter against one rate (left) and the
    stride length (right), folds and zero-flight ends marked.

    Arguments:
        docs: family objects (the `families` of `jaxbrach continue FILES... --json`).
        out_path: the PNG file to write.
        rate: the 0-based index of the rate drawn on the left.

    Returns:
        The file written.
    """
    fig = new_figure(10, 4.2)
    ax1, ax2 = fig.subplots(1, 2)
    for k, doc in enumerate(docs):
        pts = doc["branch"]
        if not pts:
            continue
        p = [q["param"] for q in pts]
        line = ax1.plot(p, [q["rates"][rate] for q in pts], "-", lw=1.2, label=f"family {k + 1}")
        color = line[0].get_color()
        ax1.plot(p[0], pts[0]["rates"][rate], "s", color=color, ms=5)
        _mark_specials(ax1, doc, lambda q: q["rates"][rate])
        ax2.plot(p, [q["stride_length"] for q in pts], "-", lw=1.2, color=color)
        _mark_specials(ax2, doc, lambda q: q["stride_length"])
    ax1.set_xlabel(_label(docs[0]))
    ax1.set_ylabel(f"mid-swing rate {rate + 1} (1/s)")
    ax1.legend(loc="best", fontsize=7, ncol=2)
    ax2.set_xlabel(_label(docs[0]))
    ax2.set_ylabel("stride length (m)")
    _legend(ax2)
    fig.suptitle(f"{docs[0]['model']}: {len(docs)} families (squares: starts)", fontsize=10)
    return save_figure(fig, out_path)


def plot_path(legs: Sequence[dict], out_path, title: str = "") -> str:
    """branch.png of a homotopy: one panel per leg (its parameter against every rate),
    folds, branch points and zero-flight ends marked."""
    fig = new_figure(4.2 * max(len(legs), 1), 3.8)
    axes = np.atleast_1d(fig.subplots(1, max(len(legs), 1)))
    for ax, leg in zip(axes, legs, strict=False):
        pts = leg["branch"]
        p = np.asarray([q["param"] for q in pts])
        rates = np.asarray([q["rates"] for q in pts])
        for i in range(rates.shape[1]):
            ax.plot(p, rates[:, i], ".-", ms=3, lw=1, label=f"rate {i + 1}")
            _mark_specials(ax, leg, lambda q, i=i: q["rates"][i])
        ax.set_xlabel(f"{_label(leg)} — {leg['model']} ({leg['ended']})")
        ax.set_ylabel("mid-swing rate (1/s)")
        ax.legend(loc="best", fontsize=7)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, out_path)
