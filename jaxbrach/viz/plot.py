"""Pictures from Python: `jaxbrach.plot.snapshots(sol)` and friends.

Each function takes a result object (a `Solution` from `jaxbrach.solve`, a `SearchResult`,
a continuation `Family`, or the JSON object a command prints) and returns a matplotlib
`Figure` (shown by Jupyter as the cell's output; `fig.savefig(path)` writes it).  The
command line's PNG files are drawn by the same functions.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from . import branch as _branch
from . import figures as _figures
from . import floquet as _floquet
from . import stability_map as _stability_map

__all__ = [
    "atlas",
    "branch",
    "floquet",
    "gallery",
    "hand_distance",
    "search_map",
    "snapshots",
    "stability_map",
    "study",
    "summary",
]


def _record(sol, strides: int = 1):
    """The simulated stride(s) of a converged `Solution` that knows its model and gait."""
    from ..stride.reconstruct import simulate_strides

    if getattr(sol, "model", None) is None or getattr(sol, "gait", None) is None:
        raise ValueError(
            "plot needs a Solution from jaxbrach.solve (which knows its model and gait); for "
            "a StrideRecord use jaxbrach.viz.figures.plot_snapshots(model, record, None)"
        )
    if np.ndim(sol.params) != 1:
        raise ValueError("plot one solution at a time, not a batch")
    if not bool(sol.converged):
        raise ValueError(f"the solution did not converge ({sol.result_name}): nothing to draw")
    return simulate_strides(
        sol.model,
        sol.gait,
        sol.params,
        float(sol.half.t_release),
        float(sol.half.t_section),
        strides,
    )


def snapshots(sol, *, n_swing: int = 7, n_flight: int = 5, title: str | None = None) -> Figure:
    """Stick-figure snapshots of one stride below the ceiling (`jaxbrach plot`'s picture).

    Arguments:
        sol: a converged `Solution` from `jaxbrach.solve`.
        n_swing, n_flight: snapshots drawn in the swing and in the flight.
        title: the title (default: model, stride period and length).

    Returns:
        The matplotlib `Figure`.

    Raises:
        ValueError: a solution that did not converge, a batch, or one without its model.
    """
    rec = _record(sol)
    return _figures.plot_snapshots(
        sol.model, rec, None, n_swing=n_swing, n_flight=n_flight, title=title
    )


def hand_distance(sol) -> Figure:
    """The swing hand's distance to its next handhold (it arrives with zero slope: a
    zero-velocity catch) and the energies over one stride.

    Arguments:
        sol: a converged `Solution` from `jaxbrach.solve`.

    Returns:
        The matplotlib `Figure`.

    Raises:
        ValueError: as `snapshots`.
    """
    return _figures.plot_hand_distance(sol.model, _record(sol), None)


def search_map(result, *, title: str | None = None) -> Figure:
    """The energy x phase plane of a two-rate search, each guess coloured by the gait it
    converged to (failures grey by result code); the picture `search --out` writes.

    Arguments:
        result: a `SearchResult` of a model with two rates (`jaxbrach.search`).
        title: the title (default: model, gait and the number of guesses).

    Returns:
        The matplotlib `Figure`.

    Raises:
        ValueError: a result of a model with other than two rates, or without its model.
    """
    from ..searcher.guesses import mid_swing_kinetic_energy

    model, guesses = result.model, np.asarray(result.guesses)
    if model is None:
        raise ValueError(
            "this SearchResult does not record its model: draw it with "
            "jaxbrach.plot_search_map(energy, phase, labels, codes, None)"
        )
    if model.n != 2:
        raise ValueError(
            f"the search map is the energy x phase plane of two-rate models; {model.name} has "
            f"{model.n} rates"
        )
    energy = mid_swing_kinetic_energy(model, guesses[:, :2])
    phase = np.arctan2(guesses[:, 0], guesses[:, 1])
    if title is None:
        title = f"{model.name} {result.gait.kind}: {len(guesses)} guesses"
    return _figures.plot_search_map(
        energy,
        phase,
        result.labels,
        result.batch.code,
        None,
        solutions=result.solutions,
        title=title,
    )


def branch(family) -> Figure:
    """The family's parameter against every rate and against the stride length, folds,
    branch points and a zero-flight end marked (`continue --out`'s branch.png).

    Arguments:
        family: a `Family` from `jaxbrach.continue_gait`, or a family object of `jaxbrach
            continue --json` (a dict with `branch`).

    Returns:
        The matplotlib `Figure`.
    """
    return _branch.plot_branch(_family_doc(family), None)


def atlas(families, rate: int = 0) -> Figure:
    """Several families in one picture: the parameter against one rate and against the
    stride length (`continue FILES... --out`'s atlas.png).

    Arguments:
        families: `Family` objects (`jaxbrach.continue_gait`) or their dicts.
        rate: the 0-based index of the rate drawn on the left.

    Returns:
        The matplotlib `Figure`.
    """
    return _branch.plot_atlas([_family_doc(f) for f in families], None, rate=rate)


def floquet(doc: dict) -> Figure:
    """|mu| and arg mu of the Floquet multipliers along a family (`stability --along`).

    Arguments:
        doc: the object `jaxbrach.floquet_along` returns.

    Returns:
        The matplotlib `Figure`.
    """
    return _floquet.plot_floquet(doc, None)


def stability_map(doc: dict) -> Figure:
    """The outcome of every perturbed start of a `simulate --grid` map.

    Arguments:
        doc: the `jaxbrach simulate --grid ... --json` object (with `grid` and `map`).

    Returns:
        The matplotlib `Figure`.
    """
    return _stability_map.plot_stability_map(doc, None)


def _family_doc(family) -> dict:
    if isinstance(family, dict):
        return family
    from ..continuation.family import Family, family_dict

    if not isinstance(family, Family):
        what = type(family).__name__
        hint = ""
        if what == "Branch":
            hint = ": pass the Family itself (it knows its model and parameter)"
        raise TypeError(
            f"expected a Family of jaxbrach.continue_gait or its dict, got {what}{hint}"
        )
    return family_dict(family, None, None)


def summary(solutions, *, ncols: int | None = None, n_swing: int = 7, n_flight: int = 5) -> Figure:
    """Snapshots of several gaits on one page, a panel each (`jaxbrach reproduce`'s picture).

    Arguments:
        solutions: a list of converged `Solution`s, of (title, `Solution`) pairs, or of
            (title, model, `StrideRecord`) triples (records from `jaxbrach.simulate_strides`).
        ncols: panels per row (default: up to 3).
        n_swing, n_flight: snapshots drawn in each swing and flight.

    Returns:
        The matplotlib `Figure`.
    """
    items = []
    for entry in solutions:
        if isinstance(entry, tuple) and len(entry) == 3:
            items.append(entry)
            continue
        title, sol = entry if isinstance(entry, tuple) else (None, entry)
        items.append((title or f"{sol.model.name} {sol.gait.kind}", sol.model, _record(sol)))
    return _figures.plot_summary(items, None, ncols=ncols, n_swing=n_swing, n_flight=n_flight)


def gallery(entries, *, ncols: int | None = None, title: str | None = None) -> Figure:
    """Gaits sorted by gibbon score, best first, with their criteria under each.

    Arguments:
        entries: (label, model, record, judged) per gait: a title, the model, its
            `StrideRecord` (`jaxbrach.simulate_strides`) and its judgement (a search
            solution dict or a solve report with `gibbon_like`, `gibbon_score`,
            `gibbon_criteria`).
        ncols: panels per row (default: up to 3).
        title: a title for the page.

    Returns:
        The matplotlib `Figure`.
    """
    from .gallery import plot_gallery

    return plot_gallery(entries, None, ncols=ncols, title=title)


def study(result, *, per_seed: bool = True, title: str | None = None) -> Figure:
    """A parameter study: the best gait at each grid point, and each seed's own map.

    Arguments:
        result: a `ParameterStudy` (`jaxbrach.parameter_study`).
        per_seed: also draw one panel per followed gait (seed).
        title: the figure's title (default: the model and the grid).

    Returns:
        The matplotlib `Figure`.
    """
    from .study import plot_study

    return plot_study(result, None, per_seed=per_seed, title=title)
