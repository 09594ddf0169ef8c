"""Gaits of the richer models reached by homotopy from a two-link gait, with no three- or
five-link guess: `jaxbrach reproduce`'s rows marked "homotopy".

The route, found with `continue` and `homotopy` (see notebooks/05_homotopy.ipynb):

1. a two-link ricochet search at 20° (the published energy x phase grid, no guess): its
   dominant gibbon-like gait;
2. two-link -> three-link (torso.com 0 -> p_t at 20°): the published three-link gait;
3. three-link -> five-link (elbow.compliance 1e-3 -> 1, then the release 20° -> 22.3°): the
   careful path's five-link gait, after the abrupt bend the publication describes near
   compliance 0.27.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..continuation.homotopy import homotopy
from ..gait.gaits import Gait
from ..hybrid.phases import precise
from ..judge.report import solution_report
from ..model.builders import get_model
from ..searcher.guesses import energy_phase_grid
from ..searcher.run import search
from ..solver.solve import solve_point
from .published import PUBLISHED, digits_matched

GRID = 1000  # two-link search at the target release angle
ENERGY = (0.5, 30.0)  # J: the search's default energy range


def two_link_start(release_deg: float = 20.0) -> tuple[list[float], dict]:
    """The dominant gibbon-like two-link ricochet gait of a search at `release_deg`."""
    model = get_model("two-link")
    rates, _, _ = energy_phase_grid(model, GRID, ENERGY)
    res = search(model, Gait("ricochet"), rates, release_deg=release_deg)
    gibbon = [s for s in res.solutions if s.get("gibbon_like")] or res.solutions
    best = max(gibbon, key=lambda s: s.get("count", 0))
    return list(best["rates"]), {"n_distinct": len(res.solutions), "count": best.get("count")}


def _row(model, gait, point, published, route: str, t0: float, strides: int):

    n = model.n
    release = math.degrees(point[n]) if gait.ricochet else None
    sol = solve_point(model, gait, point, precise())
    report = solution_report(model, gait, sol, strides)
    row = {
        "model": model.name,
        "gait": gait.kind,
        "release_deg": release,
        "crossing": None,
        "reached_by": "homotopy",
        "route": route,
        "guess": None,
        "published_rates": None if published is None else published.values,
        "published_text": [] if published is None else list(published.rates),
        "rates": report["rates"],
        "digits_matched": 0 if published is None else digits_matched(report["rates"], published),
        "digits_printed": 0,
        "converged": report["converged"],
        "residual": report["residual"],
        "energy_drift": report["energy_drift"],
        "catch_speed": report["catch_speed"],
        "periodicity_error": report["periodicity_error"],
        "stride_length": report["stride_length"],
        "stride_period": report["stride_period"],
        "note": "reached by homotopy from a two-link gait (no three- or five-link guess)",
        "seconds": time.perf_counter() - t0,
    }
    return row, report


def reproduce_by_homotopy(strides: int = 3, progress=None) -> list[tuple[dict, tuple]]:
    """The three- and five-link rows reached by homotopy: (row, (model, gait, report)) each."""

    pub = {(p.model, p.gait): p for p in PUBLISHED}
    t0 = time.perf_counter()
    if progress:
        progress("homotopy: two-link ricochet search at 20° ...")
    rates, info = two_link_start(20.0)
    two = get_model("two-link")
    point = np.asarray([*rates, math.radians(20.0)])
    if progress:
        progress(f"homotopy: two-link gait {np.round(rates, 6)} -> three-link ...")
    h3 = homotopy(two, Gait("ricochet"), point, "three-link")
    out = []
    if h3.final is None:
        return out
    route3 = (
        f"two-link ricochet search at 20° ({info['n_distinct']} gaits; the dominant "
        f"gibbon-like one), torso.com 0 -> p_t"
    )
    row, rep = _row(*h3.final, pub[("three-link", "ricochet")], route3, t0, strides)
    out.append((row, (h3.final[0], h3.final[1], rep)))
    t1 = time.perf_counter()
    if progress:
        progress("homotopy: three-link -> five-link (elbow.compliance), release 22.3° ...")
    h5 = homotopy(h3.final[0], h3.final[1], h3.final[2], "five-link", release_deg=22.3)
    if h5.final is not None:
        route5 = route3 + ", elbow.compliance 1e-3 -> 1, release 20° -> 22.3°"
        row, rep = _row(*h5.final, None, route5, t1, strides)
        row["note"] += "; the careful path's end (not the published gibbon-like gait)"
        out.append((row, (h5.final[0], h5.final[1], rep)))
    return out
