"""Locating folds and branch points between two branch points, and the other branch's
direction at a branch point."""

from __future__ import annotations

import numpy as np

from ..solver.results import result_name
from .points import Continuation, Follower, Point, Special, distance, to_point


def _quantity(kind: str, pt: Point) -> float:
    return pt.tau[-1] if kind == "fold" else pt.det


def locate(
    follower: Follower, p: Point, q: Point, kind: str, settings: Continuation, after: int
) -> Special:
    """Regula falsi (Illinois) on the arclength sigma in (0, q.ds) for the zero of tau's
    parameter component (fold) or of det [J_z; (w tau)^T] (branch point); each trial is a
    corrector call from p.  Returns the best point found (the bracket end nearest zero if
    a trial fails; then `located` is False: no trial between the two points corrected)."""
    lo, hi = (0.0, _quantity(kind, p)), (q.ds, _quantity(kind, q))
    best = p if abs(lo[1]) < abs(hi[1]) else q
    located = False
    side = 0
    for _ in range(settings.locate_iters):
        sigma = lo[0] - lo[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
        args = follower.arclength_args(p, sigma)
        s = follower.call(*args)
        far = distance(follower.metric, s.x, args[0]) > settings.max_correction * max(sigma, 1e-12)
        if result_name(s.result) != "successful" or far:  # failed, or jumped off the branch
            break
        trial = to_point(s, sigma)
        located = True
        v = _quantity(kind, trial)
        if abs(v) < abs(_quantity(kind, best)):
            best = trial
        if np.sign(v) == np.sign(lo[1]):
            lo = (sigma, v)
            hi = (hi[0], hi[1] / 2) if side == -1 else hi
            side = -1
        else:
            hi = (sigma, v)
            lo = (lo[0], lo[1] / 2) if side == 1 else lo
            side = 1
        if abs(hi[0] - lo[0]) < 1e-10:
            break
    direction = other_direction(best, follower.metric) if kind == "branch_point" else None
    return Special(kind, best, after, direction, located)


def other_direction(pt: Point, metric) -> np.ndarray:
    """At a branch point J_z has a 2-d kernel; the other branch leaves along the kernel
    vector w-orthogonal to the branch's own tangent (scaled units, w-normalised)."""
    w = np.asarray(metric.weight)
    _, _, vt = np.linalg.svd(pt.J_z)
    kernel = vt[-2:]  # the two right singular vectors of the smallest singular values
    tau = pt.tau / np.sqrt(np.sum(w * pt.tau**2))
    coef = kernel @ (w * tau)
    v = kernel.T @ np.array([-coef[1], coef[0]])  # in the kernel, w-orthogonal to tau
    return v / np.sqrt(np.sum(w * v**2))
