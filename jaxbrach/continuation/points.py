"""What a continuation works with: its settings (`Continuation`), the points of a branch
(`Point`), located folds and branch points (`Special`), a followed branch (`Branch`) and the
`Follower` that runs the compiled corrector for one branch.  `branch.py` follows a branch
with them, `special.py` locates its folds and branch points."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..gait.problem import ShootingProblem
from ..hybrid.phases import Integrator
from .corrector import CORRECTOR, Metric, Step, correct

ENDED = ("reached", "zero_flight", "left_range", "ds_min", "max_steps", "interrupted")


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM under `infra.interrupt.interrupts_raised`) while following:
    a KeyboardInterrupt that carries what was done so far in `partial` (`follow`: the
    `Branch` of the points accepted, ended "interrupted"; `continue_gait`: that branch's
    `Family`; `homotopy`: the `Homotopy` of the legs run)."""

    def __init__(self, partial):
        super().__init__("interrupted")
        self.partial = partial


@dataclasses.dataclass(frozen=True)
class Continuation:
    """Continuation settings (scaled units: each unknown divided by its `scale`).

    Arguments:
        ds: the first arclength step.
        ds_min: the smallest step before the branch gives up ("ds_min").
        ds_max: the largest step.
        theta: weight of the state against the parameter in the arclength (BifurcationKit's
            theta: `<dx, tau_x> theta/N + dp tau_p (1 - theta) = ds`).
        max_points: points per branch at most.
        max_turn_deg: a step whose tangent turned by more than this is retried at ds/2.
        grow: ds *= grow after a correction of at most `fast_steps` Newton steps.
        fast_steps: see `grow`.
        zero_flight_s: a ricochet branch whose flight time falls below this (s) while
            shrinking has reached its zero-flight end.
        locate_iters: regula falsi iterations to locate a fold or branch point.
        max_correction: a correction that moved the point by more than this times ds from
            its prediction (w-norm, scaled units) is a jump to another branch: retried at
            ds/2 (with the angle guard, what keeps the path on its branch).
        method: "palc" (pseudo-arclength: passes folds) or "natural" (natural-parameter
            continuation: the parameter stepped by ds * its scale, the rest predicted along
            the tangent and corrected at that parameter; it cannot pass a fold, where it
            stops with ds_min).
    """

    ds: float = 0.05
    ds_min: float = 1e-4
    ds_max: float = 0.4
    theta: float = 0.5
    max_points: int = 300
    max_turn_deg: float = 10.0
    grow: float = 1.5
    fast_steps: int = 3
    zero_flight_s: float = 1e-3
    locate_iters: int = 10
    max_correction: float = 0.5
    method: str = "palc"

    def __post_init__(self):
        """Refuse settings that cannot work, when they are built (as BifurcationKit's
        ContinuationPar does), not steps later."""
        if self.method not in ("palc", "natural"):
            raise ValueError(f"method must be 'palc' or 'natural', got {self.method!r}")
        if not 0 < self.ds_min <= abs(self.ds) <= self.ds_max:
            raise ValueError(
                f"need 0 < ds_min <= |ds| <= ds_max, got ds_min={self.ds_min}, ds={self.ds}, "
                f"ds_max={self.ds_max}"
            )
        if not 0 <= self.theta <= 1:
            raise ValueError(f"theta must be in [0, 1], got {self.theta}")
        for name in ("max_points", "fast_steps", "locate_iters"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
        if not self.grow >= 1:
            raise ValueError(f"grow must be >= 1 (ds *= grow after a fast step), got {self.grow}")
        if not 0 < self.max_turn_deg <= 180:
            raise ValueError(f"max_turn_deg must be in (0, 180], got {self.max_turn_deg}")
        if not (self.zero_flight_s > 0 and self.max_correction > 0):
            raise ValueError(
                f"zero_flight_s and max_correction must be > 0, got {self.zero_flight_s}, "
                f"{self.max_correction}"
            )


@dataclasses.dataclass
class Point:
    """One point of a branch (NumPy)."""

    x: np.ndarray  # the problem's unknowns (parameter last)
    point: np.ndarray  # the gait's point: rates..., release (rad)
    residual: float
    steps: int
    ds: float  # the step that reached it (0 for the start)
    tau: np.ndarray  # tangent (scaled units)
    det: float
    J_z: np.ndarray
    t_release: float
    t_section: float
    release_rate: float
    stride_length: float

    @property
    def param(self) -> float:
        return float(self.x[-1])

    def __repr__(self) -> str:  # (the dataclass's prints every array, J_z included)
        rates = ", ".join(f"{v:.10g}" for v in self.point)
        return (
            f"Point(param {self.param:.10g}; point {rates}; residual {self.residual:.1e}, "
            f"{self.steps} Newton step(s), ds {self.ds:.3g})"
        )

    @property
    def flight_time(self) -> float:
        return self.t_section - self.t_release


@dataclasses.dataclass
class Special:
    """A located fold or branch point: `kind`, the point, and for a branch point the other
    branch's direction (scaled units), from the 2-d kernel of J_z."""

    kind: str  # "fold" or "branch_point"
    at: Point
    after: int  # index of the branch point before it
    direction: np.ndarray | None = None
    located: bool = True  # a corrector trial between the two points converged


@dataclasses.dataclass
class Branch:
    """A followed branch: its points, the special points on it, and why it ended.

    Attributes:
        problem: the `ShootingProblem` continued (its last unknown is the parameter).
        metric: the scaled, weighted inner product of the arclength (`Metric`).
        points: the accepted points, in order (`Point`: unknowns `x`, the gait's `point`,
            residual, tangent, flight and section times, stride length).
        folds: located folds (`Special`: the parameter's tangent component changes sign).
        branch_points: located branch points (det [J; tau^T] changes sign), each with the
            other branch's direction.
        ended: why it stopped, one of `ENDED`: "reached", "zero_flight", "left_range",
            "ds_min", "max_steps", "interrupted" (`Interrupted`).
        message: the same, for a reader.
        final: the point at `to` when reached, else the last point.
    """

    problem: ShootingProblem
    metric: Metric
    points: list[Point]
    folds: list[Special]
    branch_points: list[Special]
    ended: str
    message: str
    final: Point | None = None  # the point at `to` when reached, else the last point

    def __repr__(self) -> str:  # (the dataclass's would print the whole problem)
        name = self.problem.unknowns[-1]
        vals = [p.param for p in self.points]
        span = f" from {vals[0]:.6g} to {vals[-1]:.6g}" if vals else ""
        units = " (rad)" if name == "release" else ""
        return (
            f"Branch in {name}{units}: {len(self.points)} points{span}, {len(self.folds)} "
            f"fold(s), {len(self.branch_points)} branch point(s), ended {self.ended} "
            f"({self.message})"
        )


def to_point(s: Step, ds: float) -> Point:
    f = lambda a: float(np.asarray(a))  # noqa: E731
    return Point(
        np.asarray(s.x),
        np.asarray(s.point),
        f(s.residual_max),
        int(s.steps),
        ds,
        np.asarray(s.tau),
        f(s.det),
        np.asarray(s.J_z),
        f(s.t_release),
        f(s.t_section),
        f(s.release_rate),
        f(s.stride_length),
    )


class Follower:
    """The corrector calls of one branch (one problem, one metric, one integrator)."""

    def __init__(self, problem: ShootingProblem, point, metric: Metric, integ: Integrator):
        self.problem, self.metric, self.integ = problem, metric, integ
        self.point = jnp.asarray(point, float)
        self.K = len(problem.unknowns)

    def call(self, x_pred, a, b, tau_ref) -> Step:
        return correct(
            self.problem,
            jnp.asarray(x_pred),
            jnp.asarray(a),
            jnp.asarray(b),
            jnp.asarray(tau_ref),
            self.point,
            self.metric,
            CORRECTOR,
            self.integ,
        )

    def arclength_args(self, p: Point, ds: float, tau=None):
        """(x_pred, a, b, tau_ref): predict from p along tau (default p.tau) by ds; the
        arclength equation <a, x> = b."""
        tau = p.tau if tau is None else tau
        scale, w = np.asarray(self.metric.scale), np.asarray(self.metric.weight)
        a = w * tau / scale
        return p.x + ds * scale * tau, a, float(a @ p.x) + ds, tau

    def arclength(self, p: Point, ds: float, tau=None) -> Step:
        """Predict from p along tau (default p.tau) by ds and correct on the arclength."""
        return self.call(*self.arclength_args(p, ds, tau))

    def natural_args(self, p: Point, ds: float):
        """(x_pred, a, b, tau_ref) of a natural-parameter step: the parameter moves by
        ds * its scale along the tangent's direction, the prediction along the tangent."""
        scale = np.asarray(self.metric.scale)
        tp = p.tau[-1] if abs(p.tau[-1]) > 1e-12 else 1e-12
        h = ds / abs(tp)  # the tangent step whose parameter change is ds (scaled)
        x_pred = p.x + h * scale * p.tau
        a = np.zeros(self.K)
        a[-1] = 1.0
        return x_pred, a, float(x_pred[-1]), p.tau

    def natural(self, x_pred, value: float, tau_ref) -> Step:
        """Correct from x_pred at the parameter held at `value`."""
        a = np.zeros(self.K)
        a[-1] = 1.0
        return self.call(x_pred, a, value, tau_ref)


def distance(metric, x, y) -> float:
    """The w-norm of x - y in scaled units."""
    d = (np.asarray(x) - np.asarray(y)) / np.asarray(metric.scale)
    return float(np.sqrt(np.sum(np.asarray(metric.weight) * d**2)))
