"""`jb.simulate` and `jb.simulate_grid`: a gait simulated stride after stride with plastic
catches, from its own start, a perturbed one or a whole grid of perturbed ones, giving the
object that `jaxbrach simulate --json` prints (docs/json.md, "simulate"; the command line
builds its output with the functions here, so the two cannot drift apart).

The gait is a `Solution` of `jb.solve` (which knows its model and gait) or a solution file
(`jb.save_solution`, `jaxbrach solve --save`).  Perturbations are the command line's texts:
`energy=REL` (the kinetic energy changed by the relative amount REL) or `rate=I:DELTA`, and
grid axes `energy=LO:HI:N` or `rate=I:LO:HI:N` (`stride.specs`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import numpy as np

from ..files.solution import load_solution
from ..gait.gaits import Gait
from ..model.chain import Chain
from ..solver.solution import Solution
from ..stride.perturb import GridAxis, Perturbation, grid_perturbations
from ..stride.simulation import (
    GAIT_TOL,
    GRID_CHUNK,
    OUTCOMES,
    NotAGait,
    Simulation,
    check_gait,
    finite_or_none,
    gait_error,
    grid_batch_size,
    grid_strategy,
    simulate_gait,
    simulate_many,
)
from ..stride.specs import parse_grid_axis, parse_perturbation


def gait_of(solution) -> tuple[Chain, Gait, list[float], float | None, dict]:
    """(model, gait, mid-swing rates, release in degrees or None, record) of a `Solution`
    from `jb.solve` or of a solution file's path; `record`: what it says of its solve,
    {"converged": bool or None (not said), "residual": float or None}.

    Raises:
        TypeError: anything else (saying what to pass).
        ValueError: a batch of solutions, one that does not know its model, or a file that
            is not a solution file."""
    if isinstance(solution, (str, os.PathLike)):
        model, gait, doc = load_solution(solution)
        release = float(doc["release_deg"]) if gait.ricochet else None
        return model, gait, [float(r) for r in doc["rates"]], release, record_of(doc)
    if not isinstance(solution, Solution):
        raise TypeError(
            f"expected a Solution (from jaxbrach.solve) or a solution file's path, got "
            f"{type(solution).__name__}"
        )
    if solution.model is None or solution.gait is None:
        raise ValueError(
            "this Solution does not know its model and gait (it came from solve_problem): "
            "solve it with jaxbrach.solve, or save it with jaxbrach.save_solution and pass the file"
        )
    params = np.asarray(solution.params, float)
    if params.ndim != 1:
        raise ValueError("simulate one solution at a time, not a batch: pass sol[i]")
    model, gait = solution.model, solution.gait
    release = math.degrees(params[model.n]) if gait.ricochet else None
    record = {"converged": bool(solution.converged), "residual": float(solution.residual_max)}
    return model, gait, [float(r) for r in params[: model.n]], release, record


def record_of(doc: dict) -> dict:
    """What a solution file says of its solve: {"converged", "residual"} (None: not said)."""
    return {"converged": doc.get("converged"), "residual": doc.get("residual")}


def _specs(value, what: str) -> list:
    """None, one text (or object) or a list of them, as a list."""
    if value is None:
        return []
    if isinstance(value, (str, Perturbation, GridAxis)):
        return [value]
    if isinstance(value, (list, tuple)):
        return list(value)
    raise TypeError(f"{what} takes a spec text or a list of them, got {type(value).__name__}")


def perturbation_of(perturb, n: int, name: str = "perturb") -> Perturbation:
    """The combined perturbation of `perturb` (None, a spec text, a `Perturbation`, or a
    list of either); `name`: the flag or argument, for messages.

    Raises:
        ValueError: a malformed spec."""
    base = Perturbation()
    for spec in _specs(perturb, name):
        if not isinstance(spec, Perturbation):
            spec = parse_perturbation(_text(spec, name), n, name)
        base = base.combine(spec)
    return base


def grid_axes_of(grid, n: int, name: str = "grid") -> list[GridAxis]:
    """The axes of `grid` (a spec text, a `GridAxis`, or a list of either).

    Raises:
        ValueError: a malformed spec, or no axis."""
    axes = [
        a if isinstance(a, GridAxis) else parse_grid_axis(_text(a, name), n, name)
        for a in _specs(grid, name)
    ]
    if not axes:
        raise ValueError(f"{name}: give at least one axis, energy=LO:HI:N or rate=I:LO:HI:N")
    return axes


def _text(spec, name: str) -> str:
    if not isinstance(spec, str):
        raise TypeError(f"{name}: expected a spec text such as 'energy=1e-3', got {spec!r}")
    return spec


def check_strides(strides, name: str = "strides") -> int:
    if isinstance(strides, bool) or not isinstance(strides, (int, np.integer)) or strides < 1:
        raise ValueError(f"{name} must be a whole number >= 1, got {strides!r}")
    return int(strides)


def start_check(model: Chain, gait: Gait, rates, release_deg, record: dict, check: bool) -> dict:
    """Whether the start is a gait of its model: its record (`gait_of`) does not say it
    failed to converge, and one stride of the stride map from it comes back within
    GAIT_TOL (`stride.simulation.check_gait`).  Returns the keys the output carries,
    {"start_is_gait", "start_gait_error"}; with `check`, a start that is no gait raises
    `NotAGait` (its `what` says why, the caller says what to do)."""
    if record.get("converged") is False:
        res = record.get("residual")
        words = f" (residual {res:.2g})" if isinstance(res, (int, float)) else ""
        if check:
            raise NotAGait.of(model, gait, f"its solve did not converge{words}", residual=res)
        return {"start_is_gait": False, "start_gait_error": None}
    release = math.radians(release_deg) if release_deg is not None else None
    err = (check_gait if check else gait_error)(model, gait, rates, release)
    ok = bool(err <= GAIT_TOL)
    return {"start_is_gait": ok, "start_gait_error": err if math.isfinite(err) else None}


def _refused(e: NotAGait) -> NotAGait:
    """`e` with what to do at the Python edge."""
    return NotAGait(
        f"{e.what}; solve it first (jaxbrach.solve), or pass check=False to simulate this "
        "start anyway",
        e.error,
        e.residual,
    )


# ------------------------------------------------------------------ the JSON objects
def head_doc(model: Chain, gait: Gait, rates, release_deg, strides: int, base) -> dict:
    """The keys of `simulate`'s object that say what was simulated."""
    return {
        "model": model.name,
        "gait": gait.kind,
        "release_deg": release_deg,
        "crossing": gait.crossing if not gait.ricochet else None,
        "rates": list(rates),
        "strides_requested": strides,
        "perturbation": base.to_dict() if base.specs else None,
    }


def strides_doc(model: Chain, head: dict, sim: Simulation) -> dict:
    """`simulate`'s object for one simulated start (`head`: `head_doc`)."""
    return {
        **head,
        "start_rates": [float(x) for x in np.asarray(sim.start)[model.n :]],
        "energy_start": sim.energy0,
        "strides": [{k: finite_or_none(v) for k, v in s.items()} for s in sim.strides],
        "outcome": sim.outcome,
        "reason": sim.reason,
        "energy_lost": sim.energy_lost,
        "strides_survived": sim.strides_survived,
        "result": sim.result,
    }


def grid_doc(head: dict, axes: list[GridAxis], entries: list[dict], oks: list[bool]) -> dict:
    """`simulate --grid`'s object of the grid points' `map` entries (`Simulation.summary`)
    and whether each ran (`Simulation.ok`)."""
    counts = {k: sum(e["outcome"] == k for e in entries) for k in OUTCOMES}
    return {
        **head,
        "grid": {"axes": [a.to_dict() for a in axes], "shape": [len(a.values) for a in axes]},
        "map": entries,
        "outcomes": {k: v for k, v in counts.items() if v},
        "result": "simulated" if any(oks) else "integration failed",
    }


def simulate_in_batches(
    model, gait, rates, release, points, strides, batch, bar, sims: list, strategy: str = "auto"
):
    """`simulate_many`, one batch at a time, each batch's simulations appended to `sims` as
    it finishes (an interrupt keeps them); `bar(points, total, stride, strides)` or None.
    With the "vmap" strategy (`grid_strategy`) every batch has one size (the last padded
    with its last point: the same program, the same numbers); `release` in rad."""
    total = len(points)
    bs = grid_batch_size(total, batch)
    pad = grid_strategy(strategy) == "vmap"
    for lo in range(0, total, bs):
        part = points[lo : lo + bs]
        m = len(part)

        def show(done, _total, k, n, lo=lo, m=m):
            bar(lo + min(done, m), total, k, n)

        got = simulate_many(
            model, gait, rates, release, part + [part[-1]] * (bs - m if pad else 0), strides,
            chunk=bs, progress=None if bar is None else show, strategy=strategy,
        )  # fmt: skip
        sims += got[:m]


# ------------------------------------------------------------------ the public functions
def simulate(
    solution,
    perturb=None,
    strides: int = 3,
    *,
    check: bool = True,
    on_stride: Callable[[int, dict], None] | None = None,
) -> dict:
    """Simulate a gait stride after stride on the stride map, with plastic catches, from
    its mid-swing start or a perturbed one: what `jaxbrach simulate FILE --perturb ...
    --strides N --json` prints (without `environment`).

    Arguments:
        solution: a `Solution` from `jaxbrach.solve`, or a solution file's path.
        perturb: None, a perturbation text (`"energy=1e-3"`: the kinetic energy 0.1 %
            higher; `"rate=2:0.01"`: 0.01 1/s added to rate 2), a `Perturbation`, or a list
            of them (combined into one start).
        strides: how many strides (>= 1).
        check: refuse a start that is not a gait of its model (one stride from it does
            not come back within 1e-6, or its solve did not converge); False simulates it
            anyway, and the output says whether it is one (`start_is_gait`).
        on_stride: called as `on_stride(k, stride)` when stride k (0-based) is done.

    Returns:
        A dict: `model`, `gait`, `release_deg`, `rates`, `perturbation`,
        `start_is_gait`, `start_gait_error`, `start_rates`, `energy_start` (J), `strides`
        (one dict per stride), `outcome`, `reason`, `energy_lost`, `strides_survived`,
        `result`
        (docs/json.md, "simulate").

    Raises:
        TypeError: `solution` is neither a Solution nor a path.
        ValueError: a malformed perturbation, strides < 1, a file that is not a solution
            file, or (`NotAGait`, with `check`) a start that is not a gait.
    """
    model, gait, rates, release_deg, record = gait_of(solution)
    strides = check_strides(strides)
    base = perturbation_of(perturb, model.n)
    try:
        start = start_check(model, gait, rates, release_deg, record, check)
    except NotAGait as e:
        raise _refused(e) from None
    release = math.radians(release_deg) if release_deg is not None else None
    pert = base if base.specs else None
    sim = simulate_gait(
        model, gait, rates, release, strides, perturbation=pert, on_stride=on_stride
    )
    head = {**head_doc(model, gait, rates, release_deg, strides, base), **start}
    return strides_doc(model, head, sim)


def simulate_grid(
    solution,
    grid,
    perturb=None,
    strides: int = 3,
    *,
    check: bool = True,
    batch: int = GRID_CHUNK,
    progress: Callable[[int, int, int, int], None] | None = None,
    strategy: str = "auto",
) -> dict:
    """Simulate a whole grid of perturbed starts of a gait, a batch at a time: what
    `jaxbrach simulate FILE --grid ... --strides N --json` prints (without `environment`
    and `figure`; `jb.plot.stability_map(doc)` draws it).

    Arguments:
        solution: a `Solution` from `jaxbrach.solve`, or a solution file's path.
        grid: a grid axis (`"energy=LO:HI:N"`, `"rate=I:LO:HI:N"`: N evenly spaced values),
            a `GridAxis`, or a list of them (their Cartesian product, the first axis
            slowest).
        perturb: a perturbation added to every grid point (as in `simulate`).
        strides: strides per start (>= 1).
        check: refuse a gait start that is not a gait (as in `simulate`).
        batch: grid points per batch (with the "vmap" strategy, per compiled program).
        strategy: "map" (each point through the one-stride program; the CPU default),
            "vmap" (a batch in one vmapped program; the accelerators' default) or "auto"
            (`stride.simulation.grid_strategy`).  The same outcomes; on CPU "map" runs
            3-4x faster and compiles nothing new.
        progress: called as `progress(points, points_total, stride, strides)` after every
            stride of every batch.

    Returns:
        A dict: the keys of `simulate` that say what was simulated, `grid` (`axes`,
        `shape`), `map` (one entry per grid point: `perturbation`, `outcome`,
        `strides_survived`, `energy_lost`, `energy_start`, `energy_end`, ...), `outcomes`
        ({outcome: count}) and `result`.

    Raises:
        TypeError, ValueError: as `simulate` (`NotAGait` included); an axis given twice;
            batch < 1; an unknown strategy.
    """
    model, gait, rates, release_deg, record = gait_of(solution)
    strides = check_strides(strides)
    batch = check_strides(batch, "batch")
    grid_strategy(strategy)  # an unknown one refused before anything runs
    base = perturbation_of(perturb, model.n)
    axes = grid_axes_of(grid, model.n)
    points = grid_perturbations(axes, model.n, base, "grid")
    try:
        start = start_check(model, gait, rates, release_deg, record, check)
    except NotAGait as e:
        raise _refused(e) from None
    release = math.radians(release_deg) if release_deg is not None else None
    sims: list[Simulation] = []
    simulate_in_batches(
        model, gait, rates, release, points, strides, batch, progress, sims, strategy
    )
    head = {**head_doc(model, gait, rates, release_deg, strides, base), **start}
    return grid_doc(head, axes, [s.summary() for s in sims], [s.ok for s in sims])
