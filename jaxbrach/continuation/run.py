"""Continuation of a gait in one parameter, as a user asks for it: the problem built from
the gait and the parameter's name, the start (including a continuous-contact gait taken as
the zero-flight end of its ricochet family), the branch, and the gait at its zero-flight
end."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import jax.numpy as jnp
import numpy as np

from ..gait.angles import check_point_release, warn_radians_in_degrees_slot
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.problem import RELEASE, ShootingProblem, rate_name
from ..hybrid.phases import Integrator
from ..model.chain import Chain
from ..model.parameters import validate
from ..solver.solution import Solution, unpack_solution
from ..stride.simulation import NotAGait
from .branch import follow, start
from .corrector import Metric, unit_scales
from .family import Family
from .points import Branch, Continuation, Follower, Interrupted, Point
from .zero_flight import end_gait, end_rates, first_point, shrinking


def param_names(model: Chain, gait: Gait) -> tuple[str, ...]:
    """Every name `--param` accepts for this model and gait."""
    rates = tuple(rate_name(i) for i in range(model.n))
    return rates + (RELEASE,) + model.structure.names()


def continuation_problem(
    model: Chain, gait: Gait, param: str, fix_rates: Sequence[int] = ()
) -> ShootingProblem:
    """The problem with the free rates (and release, if it is the parameter) as unknowns and
    `param` last.

    Raises:
        ValueError: an unknown parameter (listing the names), or a family of another
            dimension than one (saying which rates to fix).
    """
    names = param_names(model, gait)
    if param not in names:
        raise ValueError(f"unknown parameter {param!r}; {model.name} has: {', '.join(names)}")
    if param == RELEASE and not gait.ricochet:
        raise ValueError("release is a ricochet parameter (a continuous gait starts its family)")
    rates = [rate_name(i) for i in range(model.n) if i not in fix_rates and rate_name(i) != param]
    unknowns = (*rates, param)
    # a held compliance: one elbow form compiled (the homotopy's compliance leg keeps both)
    problem = ShootingProblem(model.with_known_compliance(unknowns), gait, unknowns)
    extra = len(problem.unknowns) - problem.n_conditions - 1
    if extra > 0:
        raise ValueError(
            f"{model.name} {gait.kind}: the gaits form a {extra + 1}-parameter family here; "
            f"hold {extra} rate(s) with --fix-rate I (or continue in a rate: --param rate:I)"
        )
    if extra < 0:
        raise ValueError(
            f"{model.name} {gait.kind}: {len(problem.unknowns)} unknowns for "
            f"{problem.n_conditions} conditions: free {-extra} more rate(s)"
        )
    return problem


def to_internal(param: str, value: float) -> float:
    return math.radians(value) if param == RELEASE else float(value)


def param_range(model: Chain, param: str) -> tuple[float, float]:
    if param == RELEASE:
        return (0.0, math.pi)
    return (-math.inf, math.inf)  # named parameters: the corrector's out_of_range


def check_target(model: Chain, param: str, to: float | None) -> None:
    """Refuse a target outside the parameter's valid range.

    Raises:
        ValueError: with the range.
    """
    if to is None:
        return
    if not math.isfinite(to):
        raise ValueError(f"to must be a finite number, got {to}")
    if param == RELEASE and not 0.0 < to < 180.0:
        raise ValueError(f"to for release must be in (0, 180) degrees, got {to}")
    if param in model.params:
        validate(model.structure, {**model.parameters(), param: to})


def _gait_args(model, gait, point, param, to):
    """(model, gait, point, param, to) of `continue_gait`'s two forms (its docstring)."""
    if isinstance(model, Solution):
        if param is None:  # continue_gait(sol, param, to): shifted
            param, to, gait, point = gait, point if to is None else to, None, None
        if gait is not None or point is not None:
            raise TypeError("continue_gait(sol, param, to): a Solution brings its gait and point")
        model, gait, p = unpack_solution(model)
        return model, gait, p, param, to
    if isinstance(point, Solution):
        model, gait, point = unpack_solution(point, as_model(model), as_gait(gait, strict=False))
    if gait is None or point is None or param is None:
        raise TypeError(
            "continue_gait takes (model, gait, point, param[, to]) or (sol, param[, to]) of a "
            "Solution from jaxbrach.solve"
        )
    if not isinstance(param, str):
        raise TypeError(f"param must be a parameter's name (e.g. 'release', 'g'), got {param!r}")
    return as_model(model), as_gait(gait, strict=False), point, param, to


def continue_gait(
    model,
    gait: Gait | str | None = None,
    point=None,
    param: str | None = None,
    to: float | None = None,
    *,
    fix_rates: Sequence[int] = (),
    settings: Continuation = Continuation(),
    integrator: Integrator = Integrator(),
    on_point: Callable[[Branch], None] | None = None,
    check: bool = True,
) -> Family:
    """Follow the family of the gait at `point` (rates..., release in rad for ricochet) in
    `param` towards `to` (user units: release in degrees).  A continuous-contact gait with
    `param="release"` follows the ricochet family it is the zero-flight end of.
    `continue_gait(sol, param, to)` follows the gait of a `Solution` from
    `jaxbrach.solve` (its model, gait and point).

    The start is corrected by Newton at its own parameter value first; with `check`, a
    start that this moves by more than START_TOL (max-abs over the point) is not a gait
    and is refused (`NotAGait`): solve it first (`jaxbrach.solve`).

    Arguments:
        model: the model of the gait (or a `Solution`: then `param` and `to` follow it).
        gait: its `Gait` (or its kind).
        point: the gait's point: rates (1/s), then for ricochet the release angle (rad); or
            a `Solution` of this model and gait.
        param: "release" (degrees), "rate:I" (1-based, a held rate) or a named parameter
            of the model ("g", "torso.com", "elbow.compliance", ...).
        to: the target value (user units); None: follow until the branch ends.
        fix_rates: 0-based indices of rates held (besides a `rate:I` parameter), where the
            family has more dimensions than one.
        settings: step sizes, guards and method (`Continuation`).
        integrator: the integration settings of the corrector.
        on_point: called with the `Branch` so far after every accepted point (progress).
        check: refuse a start that is not a gait (above); False follows the family from
            wherever Newton corrects the start to.

    Returns:
        A `Family`: `family.branch.ended` says why it stopped ("reached" when `to` was).

    Raises:
        TypeError: a gait or parameter not given.
        ValueError: bad parameter, target, or a family of another dimension; a ricochet
            point's release not in (0, pi) radians (said so where it looks like degrees).
        NotAGait: (a ValueError) with `check`, a start that is not a gait.
        RuntimeError: the start does not correct to a solution.
        Interrupted: Ctrl-C while following; its `partial` is the `Family` of the points
            accepted so far (ended "interrupted").

    Warns:
        ReleaseUnitWarning: `to` for the release below 2 (degrees): is it in radians?
    """
    model, gait, point, param, to = _gait_args(model, gait, point, param, to)
    if param == RELEASE and to is not None:
        warn_radians_in_degrees_slot(to, "to")
    check_point_release(np.asarray(point, float), model.n, gait)
    prep = prepare(model, gait, point, param, to, fix_rates, settings, integrator)
    if check and prep.start_gait is None:  # (a continuous gait's ricochet family: its own start)
        check_start(model, gait, point, prep.first.point)
    try:
        br = follow(
            prep.follower,
            prep.first,
            settings,
            prep.target,
            param_range(model, param),
            prep.gait.ricochet,
            on_point,
        )
    except Interrupted as e:  # the points so far, as the family's (partial) branch
        raise Interrupted(
            Family(prep.model, prep.gait, param, e.partial, start_gait=prep.start_gait)
        ) from None
    return finish(prep, br)


START_TOL = 1e-6  # a gait's start corrects by at most this (max-abs over its point)


def check_start(model: Chain, gait: Gait, given, corrected) -> None:
    """`NotAGait` where Newton moved the start `given` by more than START_TOL to
    `corrected` (the nearest gait of the family at the start's parameter value)."""
    given, corrected = np.asarray(given, float), np.asarray(corrected, float)
    if given.shape != corrected.shape:
        return
    moved = float(np.max(np.abs(corrected - given))) if given.size else 0.0
    if not moved <= START_TOL:
        near = ", ".join(f"{v:.6g}" for v in corrected)
        why = f"Newton moved its start by {moved:.1e} (> {START_TOL:g}) to a gait at {near}"
        e = NotAGait.of(model, gait, why, error=moved)  # `what` without what to do, and:
        e.args = (f"{e.what}; solve it first (jaxbrach.solve), or pass check=False",)
        raise e


@dataclasses.dataclass
class Prepared:
    """A family ready to follow: its follower (problem, metric), first point and target."""

    model: Chain
    gait: Gait
    param: str
    to: float | None  # user units
    target: float | None  # the problem's units
    follower: Follower
    first: Point
    start_gait: Gait | None
    fix_rates: tuple[int, ...]
    integrator: Integrator


def prepare(
    model, gait, point, param, to, fix_rates=(), settings=Continuation(), integrator=Integrator()
) -> Prepared:
    """Check the input, build the problem and correct the first point (see
    `continue_gait`)."""
    check_target(model, param, to)
    anon = model.anonymous()
    target = None if to is None else to_internal(param, to)
    start_gait = None
    if param == RELEASE and not gait.ricochet:
        start_gait, gait = gait, Gait("ricochet", crossing=gait.crossing)
        problem = continuation_problem(anon, gait, RELEASE, fix_rates)
        follower, first = first_point(problem, anon, gait, point, fix_rates, integrator, settings)
    else:
        problem = continuation_problem(anon, gait, param, fix_rates)
        x0 = np.asarray(problem.pack(jnp.asarray(point, float)))
        metric = Metric.make(unit_scales(problem, x0, target), settings.theta)
        follower = Follower(problem, jnp.asarray(point, float), metric, integrator)
        first = start(follower, x0, 1.0 if target is None else math.copysign(1.0, target - x0[-1]))
    return Prepared(
        model, gait, param, to, target, follower, first, start_gait, tuple(fix_rates), integrator
    )


def finish(prep: Prepared, br: Branch) -> Family:
    """The followed branch as a `Family`: the target's name in its message, and at a
    zero-flight end the continuous gait there (`zero_flight.end_rates`: a ricochet branch
    whose flight shrank to zero; one whose flight was only shrinking where it ended is
    said to end so where the rates there do reach zero flight)."""
    if br.ended == "reached":
        br.message = f"reached {prep.param} = {prep.to:.10g}"
    fam = Family(prep.model, prep.gait, prep.param, br, start_gait=prep.start_gait)
    if shrinking(br) and br.ended in ("zero_flight", "ds_min"):
        here = fam.model_at(br.points[-1])  # the model where the flight vanishes
        rates = end_rates(here.anonymous(), prep.gait, br, prep.fix_rates, prep.integrator)
        if rates is not None:
            br.ended, br.message = "zero_flight", "the flight time shrank to zero"
            fam.end_gait_def, fam.end_gait = end_gait(
                here, prep.gait, rates, br.points[-1], prep.fix_rates
            )
            fam.end_model = here
    if prep.to is not None and br.ended not in ("reached", "interrupted"):
        br.message += not_reached(fam, prep.to)
    return fam


def not_reached(fam: Family, to: float) -> str:
    """The words a branch that ended short of `to` adds to its message: the range of the
    parameter it covered (the family turned away before `to`, or ended)."""
    vals = [fam.user_value(p.param) for p in fam.branch.points]
    if not vals:
        return ""
    units = " degrees" if fam.param == RELEASE else ""
    return (
        f"; {fam.param} = {to:.10g}{units} was not reached: the branch covered "
        f"{min(vals):.6g} to {max(vals):.6g}{units}"
    )


def switch_branch(
    fam: Family,
    bp,
    sign: float = 1.0,
    to: float | None = None,
    settings: Continuation = Continuation(),
    integrator: Integrator = Integrator(),
) -> Family:
    """Follow the other branch at a located branch point `bp` (a `Special` of
    `fam.branch.branch_points`) in the direction `sign * bp.direction` (the kernel vector of
    J_z w-orthogonal to the family's own tangent), towards `to` (user units)."""
    br = fam.branch
    follower = Follower(br.problem, jnp.asarray(br.points[0].point), br.metric, integrator)
    first = dataclasses.replace(bp.at, tau=sign * np.asarray(bp.direction), ds=0.0)
    target = None if to is None else to_internal(fam.param, to)
    other = follow(
        follower, first, settings, target, param_range(fam.model, fam.param), fam.gait.ricochet
    )
    if other.ended == "reached":
        other.message = f"reached {fam.param} = {to:.10g}"
    return Family(fam.model, fam.gait, fam.param, other, start_gait=fam.start_gait)
