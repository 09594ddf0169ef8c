"""The picture of a parameter study (`jaxbrach.continuation.study.parameter_study`): a map over
the two parameters per followed gait, and one for the best gait at each point.

Colour: gibbon-like (green), a gait that is not gibbon-like (orange), no gait found (grey).
Hatching: the failed criterion with the largest deviation (`judge.gibbon`), one pattern
per criterion, named in the legend.  A dot: the same gait as an earlier panel's seed found
there.  A star: the model's own parameters (where the seeds were solved).
"""

from __future__ import annotations

import numpy as np

from .poses import new_figure, save_figure
from .stability_map import cell_edges

OUTCOME_COLOURS = ("#1b9e77", "#e6901a", "#c8c8c8")
"""Fill colours of the outcomes, in the order of `continuation.study_result.OUTCOMES`."""

HATCHES = ("////", "\\\\\\\\", "xxx", "...", "++", "oo", "||", "--", "**", "OO")

UNITS = {
    "mass": "kg",
    "com": "m from the shoulder",
    "length": "m",
    "inertia": "kg m²",
    "g": "m/s²",
    "compliance": "0 locked .. 1 free",
}


def axis_label(name: str) -> str:
    """A parameter's name with its unit, as the axes show it.

    Arguments:
        name: a named model parameter ("arm.mass").

    Returns:
        The label ("arm.mass (kg)"; the name alone where the unit is not known).
    """
    field = name.rpartition(".")[2]
    unit = UNITS.get(field)
    if field == "com" and name.startswith("torso"):
        unit = "m below the shoulder"
    return f"{name} ({unit})" if unit else name


def _panel(ax, study, outcome, reason, dots, hatch_of: dict, title: str) -> None:
    """One map: outcome colours, reason hatches, duplicate dots, the model's point."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Rectangle

    xs, ys = study.values
    xe, ye = cell_edges(xs), cell_edges(ys)
    cmap = ListedColormap(OUTCOME_COLOURS)
    norm = BoundaryNorm(np.arange(len(OUTCOME_COLOURS) + 1) - 0.5, len(OUTCOME_COLOURS))
    ax.pcolormesh(xe, ye, outcome, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.4)
    for (i, j), why in np.ndenumerate(reason):
        if why and outcome[i, j] == 1:
            ax.add_patch(
                Rectangle(
                    (xe[j], ye[i]),
                    xe[j + 1] - xe[j],
                    ye[i + 1] - ye[i],
                    fill=False,
                    hatch=hatch_of[why],
                    edgecolor="#5a3a00",
                    linewidth=0.0,
                )
            )
    if dots is not None and dots.any():
        ii, jj = np.nonzero(dots)
        ax.plot(np.asarray(xs)[jj], np.asarray(ys)[ii], ".", color="k", ms=3)
    ax.plot([study.base[0]], [study.base[1]], "*", color="k", ms=11, mec="white", mew=0.8)
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel(axis_label(study.names[0]), fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _best_reason(study) -> np.ndarray:
    ii, jj = np.indices(study.best.shape)
    r = study.reason[np.maximum(study.best, 0), ii, jj]
    return np.where(study.best >= 0, r, "")


def _legend(fig, hatch_of: dict, any_dots: bool) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from ..continuation.study_result import OUTCOMES

    handles = [Patch(facecolor=c, label=o) for c, o in zip(OUTCOME_COLOURS, OUTCOMES)]
    handles += [
        Patch(facecolor=OUTCOME_COLOURS[1], hatch=h, edgecolor="#5a3a00", label=f"fails {r}")
        for r, h in hatch_of.items()
    ]
    handles.append(Line2D([], [], marker="*", ls="", color="k", ms=9, label="the model's own"))
    if any_dots:
        handles.append(
            Line2D([], [], marker=".", ls="", color="k", label="same gait as a seed before")
        )
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 5), fontsize=7)


def plot_study(study, out_path=None, *, per_seed: bool = True, title: str | None = None):
    """Draw a parameter study: the best gait at each point, and each seed's own map.

    Arguments:
        study: a `ParameterStudy` (`jaxbrach.continuation.study.parameter_study`).
        out_path: where to write the PNG; None: return the figure.
        per_seed: also draw one panel per followed gait (seed).
        title: the figure's title (default: the model and the grid).

    Returns:
        The matplotlib `Figure` when `out_path` is None, else the path written.
    """
    seeds = study.seeds if per_seed else []
    reasons = [r for r in np.unique(study.reason) if r]
    hatch_of = {r: HATCHES[k % len(HATCHES)] for k, r in enumerate(sorted(reasons))}
    n = 1 + len(seeds)
    fig = new_figure(3.3 * n + 0.6, 4.1)
    fig.set_layout_engine("constrained")
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True))
    _panel(axes[0], study, study.outcome, _best_reason(study), None, hatch_of, "best gait")
    any_dots = False
    for s, seed in enumerate(seeds):
        outcome = np.where(study.found[s], np.where(study.gibbon_like[s], 0, 1), 2)
        dots = study.duplicate_of[s] >= 0
        any_dots |= bool(dots.any())
        _panel(axes[s + 1], study, outcome, study.reason[s], dots, hatch_of, seed["label"])
    axes[0].set_ylabel(axis_label(study.names[1]), fontsize=8)
    _legend(fig, hatch_of, any_dots)
    ny, nx = study.outcome.shape
    fig.suptitle(
        title
        or f"{study.model}: gibbon-like gaits over {study.names[0]} x "
        f"{study.names[1]} ({nx} x {ny} points)",
        fontsize=10,
    )
    return save_figure(fig, out_path)


__all__ = ["OUTCOME_COLOURS", "axis_label", "plot_study"]
