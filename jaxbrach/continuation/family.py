"""A followed family (`Family`): the branch in the user's units, as plain data (the
`continue --json` object) and its points as solutions."""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.problem import RELEASE
from ..gait.shooting import HalfStride
from ..model.chain import Chain
from ..solver.results import RESULTS
from ..solver.solve import Solution
from .points import Branch, Point, Special

BRANCH_FORMAT = "jaxbrach-branch/1"  # `continue --json` documents (a family each)


@dataclasses.dataclass
class Family:
    """A followed family: the branch, in the user's units, and (zero-flight end) the
    continuous-contact gait it reached.

    Attributes:
        model: the model continued (named-parameter values of a point: `model_at`).
        gait: the gait of the branch (ricochet for a continuous start in "release").
        param: the parameter's name as asked ("release", "rate:I" or a named parameter).
        branch: the `Branch` (the parameter in internal units: release in rad).
        end_gait: at a zero-flight end, the continuous-contact gait reached (a `Solution`),
            else None.
        end_gait_def: that gait's `Gait` (its crossing).
        start_gait: the gait of the start point, when it differs from `gait` (a
            continuous-contact start in "release").
        end_model: the model of `end_gait` (a named parameter at its end value).
    """

    model: Chain
    gait: Gait  # the gait of the branch (ricochet for a continuous start in release)
    param: str
    branch: Branch
    end_gait: Solution | None = None
    end_gait_def: Gait | None = None
    start_gait: Gait | None = None
    end_model: Chain | None = None  # the model of end_gait (a named parameter's end value)

    def to_dict(self) -> dict:
        """The family as `jaxbrach continue --json` prints it (the `branch` points with
        the parameter in user units: release in degrees), without the command's own keys
        and the verification reports; what `jaxbrach.plot.branch` draws."""
        return family_dict(self, None, None)

    def __repr__(self) -> str:
        pts = self.branch.points
        lo, hi = (min(v), max(v)) if (v := [self.user_value(p.param) for p in pts]) else (0, 0)
        return (
            f"Family: {self.model.name} {self.gait.kind} in {self.param}: {len(pts)} points "
            f"from {lo:.6g} to {hi:.6g}, {len(self.branch.folds)} fold(s), ended "
            f"{self.branch.ended}" + ("" if self.end_gait is None else " at a continuous gait")
        )

    def user_value(self, x_param: float) -> float:
        """The parameter in the user's units (release in degrees)."""
        return math.degrees(x_param) if self.param == RELEASE else float(x_param)

    def model_at(self, p: Point) -> Chain:
        """The model with the point's named-parameter unknowns put in."""
        unknowns = self.branch.problem.unknowns
        named = {u: float(p.x[i]) for i, u in enumerate(unknowns) if u in self.model.params}
        return self.model.replace(named) if named else self.model


def as_solution(p: Point, n_state: int) -> Solution:
    """A point of a branch as a converged `Solution` (its half stride's times; states not
    kept), for the solve-style report."""
    half = HalfStride(
        jnp.asarray(p.t_release),
        jnp.zeros(n_state),
        jnp.asarray(p.t_section),
        jnp.zeros(n_state),
        RESULTS.successful,
    )
    r = jnp.asarray(p.residual)
    return Solution(
        jnp.asarray(p.point),
        r[None],
        r,
        jnp.asarray(p.steps),
        RESULTS.successful,
        half,
        jnp.asarray(p.x),
    )


def point_dict(fam: Family, p: Point) -> dict:
    """One branch point: param (user units), rates, residual, and the gait's measures."""
    n = fam.model.n
    out = {
        "param": fam.user_value(p.param),
        "rates": [float(v) for v in p.point[:n]],
        "residual": p.residual,
        "iterations": p.steps,
        "ds": p.ds,
        "stride_length": abs(p.stride_length),
        "stride_period": 2.0 * p.t_section,
    }
    if fam.gait.ricochet:
        out["release_deg"] = math.degrees(float(p.point[n]))
        out["flight_time"] = p.flight_time
    named = {
        u: float(p.x[i]) for i, u in enumerate(fam.branch.problem.unknowns) if u in fam.model.params
    }
    if named:
        out["parameters"] = named
    return out


def special_dict(fam: Family, sp: Special) -> dict:
    out = {**point_dict(fam, sp.at), "after_point": sp.after}
    if sp.direction is not None:
        scale = np.asarray(fam.branch.metric.scale)
        out["direction"] = [float(v) for v in sp.direction * scale]  # unscaled units
        out["unknowns"] = list(fam.branch.problem.unknowns)
    return out


def family_dict(fam: Family, final_report: dict | None, end_report: dict | None) -> dict:
    """The `continue --json` object (without the command's own keys)."""
    br = fam.branch
    return {
        "format": BRANCH_FORMAT,
        "model": fam.model.name,
        "gait": fam.gait.kind,
        "start_gait": (fam.start_gait or fam.gait).kind,
        "param_name": fam.param,
        "param_units": "deg" if fam.param == RELEASE else "SI",
        "parameters": fam.model.parameters(),
        "unknowns": list(br.problem.unknowns),
        "branch": [point_dict(fam, p) for p in br.points],
        "folds": [special_dict(fam, s) for s in br.folds],
        "branch_points": [special_dict(fam, s) for s in br.branch_points],
        "ended": br.ended,
        "message": br.message,
        "end_gait": end_report,
        "final": final_report,
        "n_points": len(br.points),
    }
