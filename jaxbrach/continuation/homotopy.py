"""Homotopy between models (docs/physics.md, "Homotopies between models"): a gait carried
to a richer model as a chain of continuations ("legs"), each in one parameter with the rates solved:

- two-link -> three-link: the two-link model *is* the three-link model with the torso
  hinged at its own COM (torso.com = 0); the gait (a, b) lifts to (a, b, 0) exactly, then
  torso.com grows to the target's value.
- three-link -> five-link: the three-link gait (a, b, c) lifts to (a, a, b, b, c) in the
  five-link model with locked elbows (elbow.compliance = 0) exactly.  The start is singular
  there (the forearm and upper-arm conditions coincide, and so do their rates), so the leg
  starts at compliance C_START, by Newton from the lifted gait (an O(C_START) change), and
  continues to 1.
- with `release_deg`: from a continuous-contact gait the path first follows the ricochet
  family in the release angle (towards `release_deg`, or as near as the family comes),
  then changes the model, then continues the release angle to `release_deg` in the target.

At a branch point of a leg, the other branch is followed too (both ways) and every target
gait it reaches is an `alternative`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..gait.angles import check_point_release, warn_radians_in_degrees_slot
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.problem import RELEASE
from ..model.builders import get_model
from ..model.chain import Chain
from ..solver.solve import solve_point
from .family import Family
from .points import Branch, Continuation, Interrupted
from .run import continue_gait, switch_branch

PATHS = {
    ("two-link", "three-link"): ("three-link",),
    ("three-link", "five-link"): ("five-link",),
    ("two-link", "five-link"): ("three-link", "five-link"),
}
C_START = 1e-3  # the three -> five-link leg starts at this elbow compliance


@dataclasses.dataclass
class Leg:
    """One continuation of the path: its name, the family followed, the model reached."""

    name: str
    family: Family


@dataclasses.dataclass
class Homotopy:
    """The path's legs, and the target-model gaits reached: `final` (model, gait, point)
    along the main path, `alternatives` along other branches where the path split.

    Attributes:
        source: the source model's name.
        target: the target model's name.
        legs: the continuations run, in order (`Leg`: its name — "release", "torso.com",
            "elbow.compliance" — and its `Family`).
        final: (model, gait, point) of the target-model gait reached; None if the path
            stopped before it.
        alternatives: (model, gait, point) of the gaits reached at a model leg's end along
            the other branches at its branch points.
        ended: "reached", "stopped" or "interrupted" (`Interrupted`).
        message: what happened, for a reader (which leg ended, and why).
    """

    source: str
    target: str
    legs: list[Leg]
    final: tuple[Chain, Gait, np.ndarray] | None
    alternatives: list[tuple[Chain, Gait, np.ndarray]]
    ended: str
    message: str

    def solution(self, integrator=None):
        """The final gait as a `Solution` (what `jaxbrach.solve` gives from its point: a
        Newton polish in the target model, which knows its model and gait), or None where
        the path stopped before it.  Solved on each call.

        Arguments:
            integrator: the solve's `Integrator` (default: `jaxbrach.solve`'s)."""
        if self.final is None:
            return None
        return solve_point(*self.final, integrator)


def check_path(source: str, target: str) -> None:
    """Raises ValueError (listing the paths) when there is no homotopy source -> target."""
    if (source, target) not in PATHS:
        paths = ", ".join(f"{a} -> {b}" for a, b in PATHS)
        raise ValueError(f"no homotopy from {source} to {target}; paths: {paths}")


def _target_model(name: str, source: Chain) -> Chain:
    """The embedded target model with the source's gravity."""
    return get_model(name, {"g": float(source.params["g"])})


def _lift(point: np.ndarray, source: Chain, target: Chain, ricochet: bool) -> np.ndarray:
    n = source.n
    rates, rest = list(point[:n]), list(point[n:]) if ricochet else []
    if target.name == "three-link":
        return np.asarray([*rates, 0.0, *rest])
    a, b, c = rates
    return np.asarray([a, a, b, b, c, *rest])


def _point_of(fam: Family) -> np.ndarray:
    return np.asarray(fam.branch.final.point)


def _model_of(fam: Family) -> Chain:
    return fam.model_at(fam.branch.final)


SAFE_FLIGHT_S = 0.01
"""A ricochet point carried into another model has at least this flight: nearer the
zero-flight end the release is almost tangent (theta_1 peaks just after it), and a lifted
model's integrator (other step sizes) can miss the release event (measured: at 4 ms of
flight the lifted three-link start missed it)."""


def _nearest(fam: Family, value: float) -> np.ndarray:
    """The branch point whose parameter is nearest `value` (user units), among the points
    with a flight of at least SAFE_FLIGHT_S where there are any."""
    pts = [p for p in fam.branch.points if p.flight_time >= SAFE_FLIGHT_S] or fam.branch.points
    k = int(np.argmin([abs(fam.user_value(p.param) - value) for p in pts]))
    return np.asarray(pts[k].point)


class _Path:
    """Runs the legs, collecting them (and the alternatives at branch points)."""

    def __init__(self, settings: Continuation, on_point):
        self.settings, self.on_point = settings, on_point
        self.legs: list[Leg] = []
        self.alternatives: list[tuple[Chain, Gait, np.ndarray]] = []

    def leg(self, name, model, gait, point, param, to) -> Family:
        try:
            fam = continue_gait(
                model,
                gait,
                point,
                param,
                to,
                settings=self.settings,
                on_point=None if self.on_point is None else (lambda br: self.on_point(name, br)),
                check=False,  # a leg's start is corrected: the lift into a compliant elbow
            )  # (C_START > 0) is near a gait of the target, not on one
        except Interrupted as e:  # the leg so far (ended "interrupted"), then up
            self.legs.append(Leg(name, e.partial))
            raise
        self.legs.append(Leg(name, fam))
        return fam

    def model_leg(self, source: Chain, gait: Gait, point, target: Chain):
        """Lift into the target at its embedding and continue the homotopy parameter."""
        lifted = _lift(point, source, target, gait.ricochet)
        if target.name == "three-link":
            param, start, end = "torso.com", 0.0, float(target.params["torso.com"])
        else:
            param, start, end = "elbow.compliance", C_START, 1.0
        fam = self.leg(param, target.replace({param: start}), gait, lifted, param, end)
        return fam, param, end


def homotopy(
    model: Chain,
    gait: Gait,
    point,
    to: str,
    release_deg: float | None = None,
    settings: Continuation = Continuation(),
    on_point: Callable[[str, Branch], None] | None = None,
    via_release: float | None = None,
) -> Homotopy:
    """Carry the gait at `point` (rates..., release in rad for ricochet) of `model` to the
    model named `to`; with `release_deg`, to that ricochet release angle.  A continuous
    source first follows its ricochet family to `via_release` (default `release_deg`; as
    near as the family comes), where the model changes.

    Arguments:
        model: the source model ("two-link" or "three-link").
        gait: the source gait (continuous contact or ricochet).
        point: its point: rates (1/s), then for ricochet the release angle (rad).
        to: the target model's name ("three-link" or "five-link").
        release_deg: the target release angle (degrees), reached by a release leg after
            the model legs; None: the release where the model legs end.
        settings: the continuation settings of every leg.
        on_point: called as on_point(leg name, branch so far) after every accepted point.
        via_release: for a continuous-contact source, the release angle (degrees) at which
            the model changes (default `release_deg`).

    Returns:
        A `Homotopy` (`ended` "reached" with `final`, or "stopped" with `message`).

    Raises:
        ValueError: no path, or a release angle out of range (a ricochet point's in
            radians, said so where it looks like degrees).
        RuntimeError: a leg's start does not correct to a solution.
        Interrupted: Ctrl-C; its `partial` is the `Homotopy` of the legs run so far (the
            last one ended "interrupted"), `ended` "interrupted", no `final`.
    """
    model, gait = as_model(model), as_gait(gait, strict=False)
    check_path(model.name, to)
    for what, v in (("release_deg", release_deg), ("via_release", via_release)):
        if v is not None and not (math.isfinite(v) and 0.0 < v < 180.0):
            raise ValueError(f"{what} must be in (0, 180) degrees, got {v}")
        if v is not None:
            warn_radians_in_degrees_slot(v, what)
    check_point_release(np.asarray(point, float), model.n, gait)
    if via_release is not None and gait.ricochet:
        raise ValueError("via_release applies to a continuous-contact source")
    path = _Path(settings, on_point)
    try:
        return _run(path, model, gait, np.asarray(point, float), to, release_deg, via_release)
    except KeyboardInterrupt:  # in a leg, between legs, or along an alternative
        raise Interrupted(
            Homotopy(
                model.name,
                to,
                path.legs,
                None,
                path.alternatives,
                "interrupted",
                f"interrupted in leg {len(path.legs)}",
            )
        ) from None


def _run(path: _Path, model, gait, point, to, release_deg, via_release) -> Homotopy:
    """The legs of `homotopy` (its arguments checked), run by `path`."""
    settings = path.settings
    via = release_deg if via_release is None else via_release
    if via is not None and not gait.ricochet:
        fam = path.leg("release", model, gait, point, RELEASE, via)
        gait = fam.gait
        point = _point_of(fam) if fam.branch.ended == "reached" else _nearest(fam, via)
    src = model
    for name in PATHS[(model.name, to)]:
        target = _target_model(name, src)
        fam, param, end = path.model_leg(src, gait, point, target)
        path.alternatives += _alternatives(fam, end, settings)
        if fam.branch.ended != "reached":
            return _stopped(model, to, path, f"the {param} leg ended ({fam.branch.message})")
        src, point = _model_of(fam), _point_of(fam)
    if release_deg is not None and gait.ricochet:
        here = math.degrees(point[src.n])
        if abs(here - release_deg) > 1e-9:
            fam = path.leg("release", src, gait, point, RELEASE, release_deg)
            if fam.branch.ended != "reached":
                return _stopped(model, to, path, f"the release leg ended ({fam.branch.message})")
            src, point = _model_of(fam), _point_of(fam)
    return Homotopy(
        model.name, to, path.legs, (src, gait, point), path.alternatives, "reached", f"reached {to}"
    )


def _stopped(model: Chain, to: str, path: _Path, why: str) -> Homotopy:
    return Homotopy(model.name, to, path.legs, None, path.alternatives, "stopped", why)


def _alternatives(fam: Family, end: float, settings: Continuation):
    """Follow the other branch (both ways) at each branch point of a leg to the leg's end;
    the gaits reached there."""
    out = []
    for bp in fam.branch.branch_points:
        for sign in (1.0, -1.0):
            other = switch_branch(fam, bp, sign, end, settings)
            if other.branch.ended == "reached":
                out.append((_model_of(other), fam.gait, np.asarray(other.branch.final.point)))
    return out
