"""A followed family as plain data (the `continue --json` object of CLI.md), and its points
as solutions."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..gait.problem import RELEASE
from ..gait.shooting import HalfStride
from ..model.chain import Chain
from ..solver.results import RESULTS
from ..solver.solve import Solution
from .branch import Point, Special
from .run import Family

BRANCH_FORMAT = "jaxbrach-branch/1"  # `continue --json` documents (a family each)


def model_at(fam: Family, p: Point) -> Chain:
    """The model with the point's named-parameter unknowns put in."""
    named = {
        u: float(p.x[i]) for i, u in enumerate(fam.branch.problem.unknowns) if u in fam.model.params
    }
    return fam.model.replace(named) if named else fam.model


def as_solution(p: Point, n_state: int) -> Solution:
    """A point of a branch as a converged `Solution` (its half stride's times; states not
    kept), for the solve-style report."""
    half = HalfStride(
        jnp.asarray(p.t_release), jnp.zeros(n_state), jnp.asarray(p.t_section),
        jnp.zeros(n_state), RESULTS.successful,
    )  # fmt: skip
    r = jnp.asarray(p.residual)
    return Solution(
        jnp.asarray(p.point), r[None], r, jnp.asarray(p.steps), RESULTS.successful, half,
        jnp.asarray(p.x),
    )  # fmt: skip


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
