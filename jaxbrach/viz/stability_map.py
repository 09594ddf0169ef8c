"""stability-map.png of `jaxbrach simulate --grid`: the outcome of every perturbed start as
a colour over the grid (one axis per grid dimension; a 1-D grid as a strip) and, in a
second panel, the strides survived (consecutive catches from the start)."""

from __future__ import annotations

import numpy as np

from .poses import new_figure, save_figure

OUTCOME_COLOURS = {
    "periodic": "#1b9e77",
    "bounded": "#7570b3",
    "settled": "#66a61e",
    "decaying": "#e6ab02",
    "missed": "#e7298a",
    "fell": "#d95f02",
    "failed": "#999999",
}


def cell_edges(values) -> np.ndarray:
    """Cell edges around evenly spaced values (one value: a cell of its own size)."""
    v = np.asarray(values, float)
    if v.size == 1:
        h = 0.5 * max(abs(v[0]), 1e-12)
        return np.array([v[0] - h, v[0] + h])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _outcome_legend(fig, present) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(color=OUTCOME_COLOURS[k], label=k) for k in OUTCOME_COLOURS if k in present]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)


def _annotate(ax, xs, ys, counts, top) -> None:
    if counts.size > 400:  # too many cells to read numbers
        return
    for (i, j), k in np.ndenumerate(counts):
        colour = "white" if k < 0.6 * top else "black"  # on viridis' dark / light end
        ax.text(xs[j], ys[i], str(int(k)), ha="center", va="center", fontsize=7, color=colour)


def plot_stability_map(doc: dict, out_path) -> str:
    """Write the stability map of a `simulate --grid` result (`doc`: its JSON, with `grid`
    of 1 or 2 axes and `map` in C order) to `out_path`; returns the path."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.ticker import MaxNLocator

    axes = doc["grid"]["axes"]
    if not 1 <= len(axes) <= 2:
        raise ValueError(f"the stability map plots 1- or 2-D grids, got {len(axes)} axes")
    shape = tuple(doc["grid"]["shape"]) if len(axes) == 2 else (1, len(axes[0]["values"]))
    names = list(OUTCOME_COLOURS)
    codes = np.array([names.index(e["outcome"]) for e in doc["map"]]).reshape(shape)
    survived = np.array([e["strides_survived"] for e in doc["map"]]).reshape(shape)
    xv = axes[-1]["values"]
    yv = axes[0]["values"] if len(axes) == 2 else [0.0]
    xe, ye = cell_edges(xv), (cell_edges(yv) if len(axes) == 2 else np.array([-0.5, 0.5]))
    strip = len(axes) == 1
    fig = new_figure(11, 3.0 if strip else 4.8)
    fig.set_layout_engine("constrained")
    ax1, ax2 = fig.subplots(1, 2)
    cmap = ListedColormap([OUTCOME_COLOURS[k] for k in names])
    norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
    ax1.pcolormesh(xe, ye, codes, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.3)
    _outcome_legend(fig, {e["outcome"] for e in doc["map"]})
    top = max(int(doc["strides_requested"]), 1)
    mesh = ax2.pcolormesh(xe, ye, survived, cmap="viridis", vmin=0, vmax=top)
    _annotate(ax2, xv, yv, survived, top)
    fig.colorbar(mesh, ax=ax2, label="strides survived")
    for ax, title in ((ax1, "outcome"), (ax2, "strides survived (consecutive catches)")):
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.yaxis.set_major_locator(MaxNLocator(5))
        ax.ticklabel_format(style="sci", scilimits=(-2, 3))
        ax.set_xlabel(_label(axes[-1]))
        ax.set_title(title, fontsize=9)
        if strip:
            ax.set_yticks([])
        else:
            ax.set_ylabel(_label(axes[0]))
    rel = f" {doc['release_deg']:.4g}°" if doc.get("release_deg") is not None else ""
    fig.suptitle(
        f"{doc['model']} {doc['gait']}{rel}: {len(doc['map'])} perturbed starts, "
        f"{doc['strides_requested']} strides each",
        fontsize=10,
    )
    return save_figure(fig, out_path)


def _label(axis: dict) -> str:
    if axis["kind"] == "energy":
        return "relative kinetic-energy change"
    return f"rate {axis['index']} change (1/s)"
