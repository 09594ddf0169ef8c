"""Following a solution family: pseudo-arclength continuation (PALC) on a `ShootingProblem`
with one unknown more than conditions (the continuation parameter last).

The loop runs on the host and calls one compiled corrector (`corrector.correct`) per step,
the same program for every step of a branch (and for every branch of one problem shape):

- predictor x + ds * scale * tau, corrector Newton on the conditions plus the arclength
  equation <tau, z - z_prev>_w = ds;
- step control: halve ds on a failed correction or on a tangent that turned by more than
  `max_turn_deg` (the angle guard that keeps a path from jumping branches), stop at
  `ds_min`; grow it by `grow` after a correction that took at most `fast_steps` steps;
- folds: tau's parameter component changes sign; branch points: det [J_z; (w tau)^T] changes
  sign; both located by regula falsi (Illinois) on the arclength from the last point; a det
  sign change that no corrector trial between the two points can locate is no branch point
  but a singular point the step crossed (a non-smooth end, or a landing on another sheet):
  the step is refused and halved, and below ds_min the branch ends there;
- the target: the branch crossing `to` is solved there exactly (natural parameter);
- ricochet: a branch whose flight time shrinks to zero has reached a continuous-contact gait
  (`ended = "zero_flight"`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..solver.results import RESULTS, result_name
from .corrector import Step
from .points import (
    Branch,
    Continuation,
    Follower,
    Interrupted,
    Point,
    Special,
    distance,
    to_point,
)
from .special import locate


def start(follower: Follower, x0, direction: float = 1.0) -> Point:
    """The start point: x0 corrected at its own parameter value, its tangent oriented so
    that the parameter moves in `direction`'s sign (the bordered system with e_p).

    Raises:
        RuntimeError: if x0 does not correct to a solution (with the result's message).
    """
    e = np.zeros(follower.K)
    e[-1] = math.copysign(1.0, direction)
    s = follower.natural(np.asarray(x0, float), float(x0[-1]), e)
    if RESULTS[s.result] != RESULTS[RESULTS.successful]:
        raise RuntimeError(
            f"the start is not a solution ({result_name(s.result)}: {RESULTS[s.result]})"
        )
    return to_point(s, 0.0)


def _ok(s: Step, cos_min: float) -> bool:
    return result_name(s.result) == "successful" and float(s.cos_turn) >= cos_min


def _crossed(a: float, b: float, target: float | None) -> bool:
    return target is not None and (a - target) * (b - target) <= 0.0 and a != b


@dataclasses.dataclass
class _State:
    points: list[Point]
    folds: list[Special]
    bps: list[Special]
    ds: float
    fails: list[str]


class Walker:
    """One branch's step control, as `propose` (the next corrector call's arguments, or
    None once the branch has ended) and `accept` (the corrector's `Step`): `follow` drives
    one walker, `batch.follow_many` several at once through one batched corrector call."""

    def __init__(self, follower, first, settings, to, param_range, ricochet):
        self.follower, self.settings, self.to = follower, settings, to
        self.range, self.ricochet = param_range, ricochet
        self.st = _State([first], [], [], settings.ds, [])
        self.cos_min = math.cos(math.radians(settings.max_turn_deg))
        self.ended, self.message = "max_steps", f"stopped after {settings.max_points} points"
        self.done, self.final = False, None

    def _end(self, ended: str, message: str) -> None:
        self.ended, self.message, self.done = ended, message, True

    def propose(self):
        """(x_pred, a, b, tau_ref) of the next arclength step, or None: the branch ended
        (max_points, or the target solved within the step ahead)."""
        st = self.st
        if self.done or len(st.points) >= self.settings.max_points:
            self.done = True
            return None
        p = st.points[-1]
        final = _target_ahead(self.follower, p, st.ds, self.to)
        if final is not None:  # the target lies within this step: solved there
            st.points.append(final)
            self.final = final
            self._end("reached", "reached the target")
            return None
        if self.settings.method == "natural":
            args = self.follower.natural_args(p, st.ds)
        else:
            args = self.follower.arclength_args(p, st.ds)
        self._pred = args[0]
        return args

    def accept(self, s: Step) -> bool:
        """Take the corrector's step; True when a point was added."""
        st, settings = self.st, self.settings
        jump = distance(self.follower.metric, np.asarray(s.x), self._pred) > (
            settings.max_correction * st.ds
        )
        if jump or not _ok(s, self.cos_min):
            name = result_name(s.result)
            return self._refuse(name if name != "successful" else ("jump" if jump else "turn"))
        p, q = st.points[-1], to_point(s, st.ds)
        found = [
            locate(self.follower, p, q, k, settings, len(st.points) - 1) for k in _changes(p, q)
        ]
        if any(sp.kind == "branch_point" and not sp.located for sp in found):
            return self._refuse("singular")  # the step crossed a singular point: see _stuck
        st.fails.clear()
        for sp in found:
            (st.folds if sp.kind == "fold" else st.bps).append(sp)
        if _crossed(p.param, q.param, self.to):
            final = _at_target(self.follower, p, q, self.to)
            if final is not None:
                st.points.append(final)
                self.final = final
                self._end("reached", "reached the target")
                return True
        st.points.append(q)
        if not self.range[0] < q.param < self.range[1]:
            self._end("left_range", f"the parameter left its range {self.range}")
        elif self.ricochet and _zero_flight(st.points, settings):
            self._end("zero_flight", "the flight time shrank to zero")
        elif q.steps <= settings.fast_steps:
            st.ds = min(st.ds * settings.grow, settings.ds_max)
        return True

    def _refuse(self, why: str) -> bool:
        """Reject the step (`why`), retry at ds / 2; below ds_min the branch ends."""
        st = self.st
        st.fails.append(why)
        st.ds /= 2.0
        if st.ds < self.settings.ds_min:
            self._end(*_stuck(st.fails, self.settings))
        return False

    def branch(self) -> Branch:
        return _branch(self.follower, self.st, self.ended, self.message, self.final)


def follow(
    follower: Follower,
    first: Point,
    settings: Continuation = Continuation(),
    to: float | None = None,
    param_range: tuple[float, float] = (-math.inf, math.inf),
    ricochet: bool = False,
    on_point: Callable[[Branch], None] | None = None,
) -> Branch:
    """Follow the branch from `first` along its tangent until `to` (the parameter's value,
    in the problem's units), the parameter's range, a zero-flight end (ricochet), ds_min or
    max_points.  `on_point(branch)` is called after every accepted point (progress)."""
    w = Walker(follower, first, settings, to, param_range, ricochet)
    try:
        while True:
            args = w.propose()
            if args is None:
                break
            added = w.accept(follower.call(*args))
            if w.done:
                break
            if added and on_point is not None:
                on_point(w.branch())
    except Interrupted:
        raise
    except KeyboardInterrupt:  # the points accepted so far, as a branch that ended here
        br = w.branch()
        br.ended, br.message, br.final = "interrupted", "interrupted", br.points[-1]
        raise Interrupted(br) from None
    return w.branch()


def _branch(follower, st: _State, ended, message, final) -> Branch:
    final = final if final is not None else st.points[-1]
    return Branch(
        follower.problem, follower.metric, st.points, st.folds, st.bps, ended, message, final
    )


def _changes(p: Point, q: Point) -> list[str]:
    out = []
    if np.sign(p.tau[-1]) * np.sign(q.tau[-1]) < 0:
        out.append("fold")
    if np.sign(p.det) * np.sign(q.det) < 0:
        out.append("branch_point")
    return out


def _at_target(follower: Follower, p: Point, q: Point, to: float) -> Point | None:
    """The solution at the parameter `to`, between p and q (linear predictor); None when
    the corrector fails or lands farther from the prediction than p is from q (another
    branch)."""
    lam = (to - p.param) / (q.param - p.param)
    x_pred = p.x + lam * (q.x - p.x)
    s = follower.natural(x_pred, to, q.tau)
    near = distance(follower.metric, s.x, x_pred) <= distance(follower.metric, p.x, q.x)
    return to_point(s, 0.0) if result_name(s.result) == "successful" and near else None


def _target_ahead(follower: Follower, p: Point, ds: float, to: float | None) -> Point | None:
    """The solution at `to` when the predictor's step from p passes it (so that a target at
    the edge of the parameter's range, e.g. elbow.compliance = 1, is reached without a
    corrector call beyond it), else None."""
    if to is None:
        return None
    scale = np.asarray(follower.metric.scale)
    ahead = p.param + ds * scale[-1] * p.tau[-1]
    if not _crossed(p.param, ahead, to):
        return None
    q_x = p.x + ds * scale * p.tau
    lam = (to - p.param) / (ahead - p.param)
    x_pred = p.x + lam * (q_x - p.x)
    s = follower.natural(x_pred, to, p.tau)
    near = distance(follower.metric, s.x, x_pred) <= max(ds, 1e-12)
    return to_point(s, 0.0) if result_name(s.result) == "successful" and near else None


def _zero_flight(points: list[Point], settings: Continuation) -> bool:
    if len(points) < 3:
        return False
    a, b = points[-2].flight_time, points[-1].flight_time
    return b < settings.zero_flight_s and b < a


def _stuck(fails: list[str], settings: Continuation) -> tuple[str, str]:
    if "out_of_range" in fails:
        return "left_range", "the corrector left the range of the rates or parameters"
    if "singular" in fails:
        return "ds_min", (
            f"the step fell below ds_min = {settings.ds_min:g}: every step ahead crosses a "
            "sign change of det [J_z; tau] where no corrector trial converges (J_z turns "
            "singular at a non-smooth end of the family, or the step lands on another "
            "sheet): the family ends here"
        )
    if fails and set(fails) <= {"no_section", "no_release", "jump"}:
        return "ds_min", (
            f"the step fell below ds_min = {settings.ds_min:g}: beyond this point the "
            f"{'section' if 'no_section' in fails else 'release'} event is not reached (a "
            "grazing event: the family ends at a non-smooth point)"
        )
    why = ", ".join(sorted(set(fails)))
    return "ds_min", (
        f"the step fell below ds_min = {settings.ds_min:g} (corrections failed: {why}); "
        "a smaller ds_min or max_turn_deg larger may pass"
    )
