"""Parameter studies: which values of two named model parameters admit gibbon-like gaits.

`parameter_study(model, gaits, axes={"arm.mass": xs, "arm.com": ys})` follows known gaits
(seeds, solved at the model's own parameters) over the 2-D grid xs x ys of two named
parameters (`jaxbrach params MODEL`; every other parameter held at the model's value), and
judges every gait found with the gibbon criteria of `judge.gibbon` (`judge_stride` on
one simulated stride: the same judgement as `solve`'s report).

The method: warm-started Newton, a row at a time, on one compiled program per gait.  A
grid row (every value of the first axis at one of the second) is one `jax.vmap`ped Newton
solve (`solver.newton.newton_solve`) with the parameter values traced, so every row, step
and repair pass reuses one program (static shapes: a row has len(xs) members; another grid
of that shape compiles nothing).  Per seed: (1) the seed row, nearest the model's own value
of the second parameter, fans out from the seed, each member along the straight line to its
grid point in `substeps` steps (a secant predictor); (2) each further row starts from its
neighbour towards the seed row, column by column (secant from two rows back), a member whose
neighbour failed from the nearest converged point; (3) repair passes restart a failed member
from a converged neighbour in its row until a pass gains nothing.

Why not a search at every grid point (`jaxbrach.search`)?  It finds every family, but
costs ~10^3 Newton runs per point, a dedup and a judgement of every distinct root (most no
valid gaits: 12 of 13 two-link 20 deg roots fail the verification of docs/physics.md).
Following the published gaits answers the question asked (do the publication's gibbon-like
gaits survive another arm?) at one compile per gait kind and a few Newton steps per point.
The price: "no gait" means that no followed family reached the point (a fold, or a step
the warm start could not bridge), not that the model has none there; and a Newton run may
land on another family's gait (`duplicate_of` shows where two seeds found the same gait).

Failures are result codes (`RESULTS` names; `NOT_REACHED` where no start was available),
never NaN disguised as data: where no gait was found the numbers are NaN and `found` is
False.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.problem import ShootingProblem, unknowns_from_mask
from ..hybrid.phases import Integrator
from ..hybrid.results import RESULT_NAMES, code
from ..infra.jit import jit
from ..judge.gibbon import judge_stride
from ..judge.verify import verify_gait, violations
from ..model.chain import Chain
from ..model.parameters import check_names
from ..solver.newton import Newton, newton_solve
from ..stride.reconstruct import simulate_strides
from .study_result import NOT_REACHED, ParameterStudy
from .study_result import OUTCOMES as OUTCOMES  # re-exported: the study's vocabulary

STUDY_NEWTON = Newton(max_steps=25, method="newton", rate_bound=60.0)
"""The study's Newton: a fresh Jacobian every step (the chord method took 10-24 steps on the
two-link family), at most 25, rates above 60 1/s (3x the gibbon peak rate) out of range: a
vmapped row runs as long as its slowest member."""

STUDY_INTEGRATOR = Integrator(t_max=2.0, max_steps=512, mass_solve="unrolled")
"""The study's integration: tolerances 1e-13, a phase at most 2 s (a 4 s stride, 2.7x the
gibbon criteria's longest) and 512 steps (a diverging member otherwise costs its whole row
4096 steps a Newton step: measured 5 s instead of 0.18 s a row call), unrolled mass solve."""

SUCCESS = code("successful")

TWO_LINK_SEEDS: dict[str, tuple] = {
    "fig6 continuous": ("continuous", (1.5505189108055, 11.733043896405), None),
    "fig7 continuous": ("continuous", (3.5606, 10.196), None),
    "ricochet 20 deg": ("ricochet", (7.7266, 7.5508), 20.0),
}
"""The default seeds for the two-link model: (gait, rates, release_deg).  The
published continuous gait (docs/published-gaits.md; the publication's Fig. 6), the second
continuous gait (a Fig. 7 candidate, tests/test_gibbon.py) and the dominant gibbon-like
ricochet gait at 20 deg (the start of the homotopy to the three-link model,
`reproduce.homotopy`); all gibbon-like."""


# ----------------------------------------------------------------------------- the row program
@jit
def _solve_row(problem: ShootingProblem, names: tuple, values, u0, points, newton, integ):
    """Newton for every member of a row at its own parameter values (traced), from its own
    start: (point, result code, residual max, t_release, t_section, stride length) each
    with the batch axis.  One program per gait, model structure and row length."""

    def one(v, u, p):
        model = problem.model.replace({names[0]: v[0], names[1]: v[1]})
        out = newton_solve(
            ShootingProblem(model, problem.gait, problem.unknowns), u, p, newton, integ
        )
        stride = 2.0 * model.shoulder(out.half.y_section, problem.gait.ricochet)[0][0]
        return (
            out.point,
            out.result._value,
            out.residual_max,
            out.half.t_release,
            out.half.t_section,
            stride,
        )

    return jax.vmap(one)(values, u0, points)


class _Row:
    """The compiled row program of one gait, called on host arrays; counts its calls."""

    def __init__(self, model: Chain, gait: Gait, names, newton: Newton, integ: Integrator):
        anon = model.anonymous()
        free = [True] * model.n + ([False] if gait.ricochet else [])
        unknowns = unknowns_from_mask(anon, gait, free)
        self.problem = ShootingProblem(anon.with_known_compliance(unknowns), gait, unknowns)
        self.names, self.newton, self.integ, self.n = tuple(names), newton, integ, model.n
        self.calls = 0

    def __call__(self, values, u0, points) -> dict:
        self.calls += 1
        f = jnp.asarray
        out = _solve_row(
            self.problem,
            self.names,
            f(values, float),
            f(u0, float),
            f(points, float),
            self.newton,
            self.integ,
        )
        keys = ("point", "code", "rmax", "t_release", "t_section", "stride")
        return dict(zip(keys, (np.asarray(o) for o in out)))


def row_compiles() -> int:
    """How many row programs are compiled in this process (one per gait kind, model
    structure and row length): for tests and benchmarks.

    Returns:
        The size of the row program's compilation cache.
    """
    return int(_solve_row._cached._cache_size())


# ------------------------------------------------------------------------- following a seed
class _Field:
    """One seed's solutions over the grid (host arrays, keyed as the row program's output),
    filled row by row."""

    def __init__(self, ny: int, nx: int, point0: np.ndarray):
        self.point0 = point0
        self.data = {
            k: np.full((ny, nx), np.nan) for k in ("rmax", "t_release", "t_section", "stride")
        }
        self.data["point"] = np.full((ny, nx, point0.size), np.nan)
        self.data["code"] = np.full((ny, nx), NOT_REACHED, dtype=int)

    def __getattr__(self, key):
        if key == "data":
            raise AttributeError(key)
        return self.data[key]

    @property
    def found(self) -> np.ndarray:
        return self.code == SUCCESS

    def store(self, i: int, out: dict, which: np.ndarray) -> None:
        """Row i's members `which` from a row program's output."""
        for key, arr in self.data.items():
            arr[i, which] = out[key][which]

    def nearest(self, i: int, j: int):
        """The converged point nearest (i, j) in grid steps (ties: its column), or None."""
        ii, jj = np.nonzero(self.found)
        if ii.size == 0:
            return None
        k = np.lexsort((np.abs(jj - j), np.abs(ii - i) + np.abs(jj - j)))[0]
        return self.point[ii[k], jj[k]]


def _grid_values(xs, ys, i: int) -> np.ndarray:
    return np.stack([xs, np.full(len(xs), ys[i])], axis=1)


def _run(row: _Row, vals, guess, active: np.ndarray) -> dict:
    """The row program on the `active` members; the others ride along on a copy of an
    active member's arguments (the batch keeps its shape, and no member diverges far from
    a gait: a vmapped row costs as much as its slowest member)."""
    vals, guess = np.array(vals, float), np.array(guess, float)
    k = int(np.argmax(active))
    vals[~active], guess[~active] = vals[k], guess[k]
    return row(vals, guess[:, : row.n], guess)


def _fan_out(row: _Row, field: _Field, xs, ys, i0: int, base, substeps: int) -> None:
    """Row i0 from the seed: each member along the straight line from `base` to its grid
    point in `substeps` steps, a secant predictor from the second step on; a failure at
    any step is that member's result."""
    target = _grid_values(xs, ys, i0)
    nx = len(xs)
    prev2, prev = None, np.tile(field.point0, (nx, 1))
    codes = np.full(nx, SUCCESS)
    for s in range(1, substeps + 1):
        vals = base + (s / substeps) * (target - base)
        guess = prev if prev2 is None else 2 * prev - prev2
        if not np.any(codes == SUCCESS):
            break
        out = _run(row, vals, guess, codes == SUCCESS)
        ok = (codes == SUCCESS) & (out["code"] == SUCCESS)
        codes = np.where((codes == SUCCESS) & ~ok, out["code"], codes)
        prev2, prev = prev, np.where(ok[:, None], out["point"], prev)
    out = {**out, "code": codes, "point": prev}
    field.store(i0, out, np.ones(nx, bool))


def _row_from(row: _Row, field: _Field, xs, ys, i: int, step: int) -> None:
    """Row i from row i - step (towards the seed row), column by column (secant from row
    i - 2 step where both converged); a failed neighbour: the nearest converged point."""
    nx, src, src2 = len(xs), i - step, i - 2 * step
    guess = np.tile(field.point0, (nx, 1))
    reached = np.zeros(nx, bool)
    for j in range(nx):
        if field.found[src, j]:
            g = field.point[src, j]
            if 0 <= src2 < len(ys) and field.found[src2, j]:
                g = g + (g - field.point[src2, j]) * (ys[i] - ys[src]) / (ys[src] - ys[src2])
        else:
            g = field.nearest(i, j)
        if g is not None:
            guess[j], reached[j] = g, True
    if not reached.any():
        return  # NOT_REACHED stays
    out = _run(row, _grid_values(xs, ys, i), guess, reached)
    field.store(i, out, reached)


def _repair(row: _Row, field: _Field, xs, ys, i: int) -> None:
    """Failed members of row i start again from a converged neighbour in the row (secant
    from two columns over where it converged too), until a pass gains nothing."""
    nx = len(xs)
    tried: set = set()
    while True:
        guess, todo = field.point[i].copy(), np.zeros(nx, bool)
        for j in np.nonzero(~field.found[i])[0]:
            for d in (-1, 1):
                a, b = j + d, j + 2 * d
                if 0 <= a < nx and field.found[i, a] and (j, a) not in tried:
                    g = field.point[i, a]
                    if 0 <= b < nx and field.found[i, b]:
                        g = g + (g - field.point[i, b]) * (xs[j] - xs[a]) / (xs[a] - xs[b])
                    guess[j], todo[j] = g, True
                    tried.add((j, a))
                    break
        if not todo.any():
            return
        out = _run(row, _grid_values(xs, ys, i), guess, todo)
        better = todo & (out["code"] == SUCCESS)
        field.store(i, out, better)
        if not better.any():
            return


def _follow(row: _Row, point0: np.ndarray, xs, ys, base, substeps: int | None) -> _Field:
    """One seed followed over the grid: the seed row by fan-out, then the rows outwards."""
    ny, nx = len(ys), len(xs)
    field = _Field(ny, nx, point0)
    i0 = int(np.argmin(np.abs(ys - base[1])))
    if substeps is None:
        substeps = _default_substeps(xs, ys, i0, base)
    _fan_out(row, field, xs, ys, i0, base, substeps)
    _repair(row, field, xs, ys, i0)
    for step, rows in ((1, range(i0 + 1, ny)), (-1, range(i0 - 1, -1, -1))):
        for i in rows:
            _row_from(row, field, xs, ys, i, step)
            _repair(row, field, xs, ys, i)
    return field


def _default_substeps(xs, ys, i0: int, base) -> int:
    """Fan-out steps of at most one grid spacing (per axis) to the farthest member."""
    hx = np.min(np.abs(np.diff(xs))) if len(xs) > 1 else abs(xs[0] - base[0]) or 1.0
    far = np.max(np.abs(xs - base[0])) / hx
    if len(ys) > 1:
        far = max(far, abs(ys[i0] - base[1]) / np.min(np.abs(np.diff(ys))))
    return int(min(max(math.ceil(far - 1e-9), 1), 64))


# --------------------------------------------------------------------------------- the study
def _seed_list(model: Chain, gaits) -> list[tuple[str, Gait, list, float | None]]:
    """(label, gait, rates, release_deg) of each seed."""
    if gaits is None:
        if model.name != "two-link":
            raise ValueError(f"{model.name}: pass gaits= (no default seeds but two-link's)")
        gaits = TWO_LINK_SEEDS
    items = list(gaits.items()) if isinstance(gaits, Mapping) else [(None, g) for g in gaits]
    out = []
    for k, (label, g) in enumerate(items):
        if hasattr(g, "params") and hasattr(g, "gait"):  # a Solution from jaxbrach.solve
            if g.gait is None:
                raise ValueError("a seed Solution must know its gait (use jaxbrach.solve)")
            gait, p = g.gait, np.asarray(g.params, float)
            rates, rel = list(p[: model.n]), (math.degrees(p[model.n]) if gait.ricochet else None)
        else:
            kind, rates, *rest = g
            gait, rel = as_gait(kind), (rest[0] if rest else None)
            rates = [float(r) for r in rates]
        if len(rates) != model.n or (gait.ricochet and (rel is None or gait.release_on != "angle")):
            raise ValueError(f"seed {label or k}: {model.n} rates (and release_deg for ricochet)")
        auto = f"{gait.kind}{f' {rel:g} deg' if gait.ricochet else ''} #{k}"
        out.append((label or auto, gait, rates, rel))
    return out


def _check_axes(model: Chain, axes) -> tuple[tuple[str, str], np.ndarray, np.ndarray]:
    if not isinstance(axes, Mapping) or len(axes) != 2:
        raise ValueError(
            "axes must be a dict of exactly two parameter names -> values, e.g. "
            '{"arm.mass": [...], "arm.com": [...]}'
        )
    names = tuple(axes)
    check_names(model.structure, names, model.name)
    xs, ys = (np.asarray(axes[n], float).ravel() for n in names)
    if not (xs.size and ys.size and np.all(np.isfinite(np.r_[xs, ys]))):
        raise ValueError("each axis needs at least one finite value")
    for x, y in itertools.product((xs.min(), xs.max()), (ys.min(), ys.max())):
        model.replace({names[0]: x, names[1]: y})  # raises for an invalid corner
    return names, xs, ys


def _solve_seed(row: _Row, gait: Gait, rates, rel, base, nx: int, label: str) -> np.ndarray:
    """The seed converged at the model's own parameters (on the row program itself)."""
    p0 = np.asarray(list(rates) + ([math.radians(rel)] if gait.ricochet else []), float)
    vals = np.tile(np.asarray(base, float), (nx, 1))
    out = row(vals, np.tile(p0[: row.n], (nx, 1)), np.tile(p0, (nx, 1)))
    if int(out["code"][0]) != SUCCESS:
        raise ValueError(
            f"seed {label}: no gait at the model's parameters from {list(rates)} "
            f"({RESULT_NAMES[int(out['code'][0])]})"
        )
    return out["point"][0]


def _judge_field(model, gait, names, xs, ys, f: _Field) -> dict:
    """Every found gait of a seed judged on one sampled stride (gibbon_like, score,
    because, reason: the failed criterion of largest deviation) and verified on one stride
    of the JAX stride map (violations: `judge.verify`)."""
    ny, nx = f.code.shape
    out = {
        "gibbon_like": np.zeros((ny, nx), bool),
        "score": np.zeros((ny, nx)),
        "reason": np.full((ny, nx), "", dtype=object),
        "because": [[None] * nx for _ in range(ny)],
        "violations": [[None] * nx for _ in range(ny)],
    }
    for i, j in zip(*np.nonzero(f.found)):
        m = model.replace({names[0]: xs[j], names[1]: ys[i]})
        rec = simulate_strides(m, gait, f.point[i, j], f.t_release[i, j], f.t_section[i, j], 1)
        judged = judge_stride(m, gait, rec)
        crit, failed = judged["gibbon_criteria"], judged["because"]
        out["reason"][i, j] = max(failed, key=lambda c: crit[c]["deviation"]) if failed else ""
        out["gibbon_like"][i, j], out["score"][i, j] = judged["gibbon_like"], judged["gibbon_score"]
        out["because"][i][j] = failed
        p = np.asarray(f.point[i, j], float)
        v = verify_gait(m, gait, p[: m.n], p[m.n] if gait.ricochet else None, strides=1)
        out["violations"][i][j] = violations({**v, "residual": f.rmax[i, j]})
    return out


def parameter_study(
    model: Chain | str,
    gaits=None,
    axes: Mapping | None = None,
    *,
    substeps: int | None = None,
    newton: Newton = STUDY_NEWTON,
    integrator: Integrator = STUDY_INTEGRATOR,
) -> ParameterStudy:
    """Follow gaits over a grid of two named parameters and judge each gait found
    gibbon-like or not (module docstring: the method and why).

    Arguments:
        model: the model (a `Chain` or its name); its own parameter values are where the
            seeds are solved, and the values of every parameter not on an axis.
        gaits: the seeds: a sequence (or a dict label -> seed) of converged `Solution`s
            of `model` (`jaxbrach.solve`) or (gait, rates) / (gait, rates, release_deg)
            tuples (solved here first); None: `TWO_LINK_SEEDS` (two-link only).
        axes: {first name: values, second name: values}: the grid's columns and rows
            (parameter names as `model.parameters()`, values in SI units).
        substeps: fan-out steps from the model's parameters to the seed row (None: at most
            one grid spacing a step).
        newton: Newton settings of every solve (`STUDY_NEWTON`).
        integrator: the integration settings (`STUDY_INTEGRATOR`).

    Returns:
        A `ParameterStudy`.

    Raises:
        ValueError: not two valid parameter names, an invalid grid value (e.g. a COM beyond
            its link), or a seed that does not converge at the model's parameters.
    """
    t0 = time.perf_counter()
    model = as_model(model)
    names, xs, ys = _check_axes(model, axes)
    base = np.asarray([float(model.params[n]) for n in names])
    rows, fields, seeds = {}, [], []
    for label, gait, rates, rel in _seed_list(model, gaits):
        row = rows.setdefault(gait, _Row(model, gait, names, newton, integrator))
        point0 = _solve_seed(row, gait, rates, rel, base, len(xs), label)
        fields.append((gait, _follow(row, point0, xs, ys, base, substeps)))
        seeds.append(
            {
                "label": label,
                "gait": gait.kind,
                "crossing": gait.crossing,
                "release_deg": rel,
                "rates": point0[: model.n].tolist(),
            }
        )
    t1 = time.perf_counter()
    judged = [_judge_field(model, g, names, xs, ys, f) for g, f in fields]
    t2 = time.perf_counter()
    seconds = {"solve": t1 - t0, "judge": t2 - t1, "total": t2 - t0}
    calls = sum(r.calls for r in rows.values())
    return _assemble(model, names, (xs, ys), base, seeds, fields, judged, seconds, calls)


def _assemble(model, names, values, base, seeds, fields, judged, seconds, calls):
    n = model.n
    found = np.stack([f.found for _, f in fields])
    stack = lambda key: np.stack([j[key] for j in judged])  # noqa: E731
    score = stack("score")
    best = np.where(found.any(axis=0), np.argmax(np.where(found, score, -1.0), axis=0), -1)
    like = stack("gibbon_like")
    ii, jj = np.indices(best.shape)
    best_like = like[np.maximum(best, 0), ii, jj] & (best >= 0)
    outcome = np.where(best < 0, 2, np.where(best_like, 0, 1))

    def masked(a):
        return np.where(found, a, np.nan)

    return ParameterStudy(
        model=model.name,
        names=names,
        values=values,
        base=tuple(float(b) for b in base),
        seeds=seeds,
        result=np.stack([f.code for _, f in fields]),
        found=found,
        rates=np.where(found[..., None], np.stack([f.point[..., :n] for _, f in fields]), np.nan),
        period=masked(np.stack([2 * f.t_section for _, f in fields])),
        stride_length=masked(np.stack([f.stride for _, f in fields])),
        gibbon_like=like,
        score=score,
        because=[j["because"] for j in judged],
        reason=stack("reason"),
        violations=[j["violations"] for j in judged],
        duplicate_of=_duplicates(seeds, fields),
        outcome=outcome,
        best=best,
        seconds=seconds,
        row_calls=calls,
    )


def _duplicates(seeds, fields, tol: float = 1e-6) -> np.ndarray:
    """(S, ny, nx): the first earlier seed with the same gait and point there, or -1."""
    out = np.full((len(fields),) + fields[0][1].code.shape, -1)
    for s, (gait, f) in enumerate(fields):
        for r in range(s):
            g, e = fields[r]
            if g != gait or seeds[r]["release_deg"] != seeds[s]["release_deg"]:
                continue
            same = f.found & e.found & (np.max(np.abs(f.point - e.point), axis=-1) < tol)
            out[s] = np.where((out[s] < 0) & same, r, out[s])
    return out
