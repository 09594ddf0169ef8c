"""Floquet multipliers along a followed family: a `jaxbrach.Family` (`continue_gait`) or
its plain-data form, the `jaxbrach continue --json` object (`files.branch`)."""

from __future__ import annotations

import math

import numpy as np

from ..files.branch import branch_points
from .floquet import Floquet, floquet


def _entry(param, rates, release, f: Floquet | None, error: str | None) -> dict:
    out = {"param": param, "rates": rates}
    if release is not None:
        out["release_deg"] = math.degrees(release)
    if f is None:
        return out | {"multipliers": None, "kind": None, "error": error}
    out |= {"smooth": f.smooth, "reason": f.reason}  # (not smooth: no multipliers, and why)
    d = f.to_dict()
    keys = ("multipliers", "kind", "stability", "max_abs", "abs", "arg_deg", "krein", "det")
    out |= {k: d[k] for k in keys}
    out |= {k: d[k] for k in ("symplectic_error", "fd_error", "periodicity_error")}
    J = f.jacobian
    out["half_trace"] = float(np.trace(J)) / 2 if J is not None and J.shape == (2, 2) else None
    return out


def transitions(along: list) -> list[dict]:
    """Where the kind changes between consecutive points.  For a 2 x 2 map with det ~ 1
    (elliptic iff |tr J| < 2) the change is placed by linear interpolation of
    |tr J / 2| - 1 (smooth in the parameter, unlike |mu|), with `at` the multiplier +1 or
    -1 the pair passes through; otherwise at the midpoint.  `method` says which, and
    `param` carries the digits a placement inside `between` has: rounded to a hundredth of
    the bracket's width (the change itself lies somewhere in `between`)."""
    out = []
    pts = [a for a in along if a.get("kind") is not None]
    for a, b in zip(pts, pts[1:], strict=False):
        if a["kind"] == b["kind"]:
            continue
        est, at, method = 0.5 * (a["param"] + b["param"]), None, "midpoint"
        ha, hb = a.get("half_trace"), b.get("half_trace")
        symplectic = all(q["det"] is not None and abs(q["det"] - 1.0) < 1e-6 for q in (a, b))
        if ha is not None and hb is not None and symplectic:
            ga, gb = abs(ha) - 1.0, abs(hb) - 1.0
            if ga != gb and ga * gb <= 0:
                est = a["param"] + (b["param"] - a["param"]) * ga / (ga - gb)
                method = "linear interpolation of |tr J / 2| - 1"
            at = 1.0 if (ha + hb) > 0 else -1.0
        out.append(
            {
                "from": a["kind"],
                "to": b["kind"],
                "between": [a["param"], b["param"]],
                "param": _digits(est, abs(b["param"] - a["param"])),
                "method": method,
                "at": at,
            }
        )
    return out


def _digits(x: float, width: float) -> float:
    """`x` rounded to a hundredth of `width` (its last digit the one it has)."""
    if not (width > 0 and math.isfinite(width)):
        return x
    return round(x, -math.floor(math.log10(width / 100.0)))


def floquet_along(family, *, fd: bool = True, on_point=None) -> dict:
    """Multipliers at every point of a followed family.

    Arguments:
        family: a `jaxbrach.Family` (what `jaxbrach.continue_gait` returns), or its
            plain-data form: the branch document (`jaxbrach continue ... --json`, or one of
            its `families`; `Family.to_dict()`).
        fd: also measure each Jacobian by central differences (`floquet`).
        on_point: called as on_point(i, n) after the i-th of n points (progress).

    Returns:
        A dict: "param_name", "param_units", "model", "gait", "along" (one entry per
        point: param, multipliers, kind, smooth, reason, ...) and "transitions"
        (`transitions`: where the kind changes); "smooth" False and the "reason" where
        no point has multipliers (massive hands: the map is not smooth at a gait).  A
        point the stride map does not bring back gets kind None and its `error`.

    Raises:
        ValueError: `family` is neither a Family nor a branch object
            (`files.branch.branch_points`).
    """
    doc = family.to_dict() if callable(getattr(family, "to_dict", None)) else family
    fam, gait, pts = branch_points(doc)
    along = []
    for i, (param, model, rates, release) in enumerate(pts):
        try:
            f, err = floquet(model, gait, rates, release, fd=fd), None
        except (ValueError, RuntimeError) as e:  # this point is no gait of the map: say so
            f, err = None, str(e)
        along.append(_entry(param, rates, release, f, err))
        if on_point is not None:
            on_point(i + 1, len(pts))
    smooth = [a.get("smooth") for a in along]
    none = bool(along) and not any(smooth)  # no point has multipliers: say why, once
    reasons = [a.get("reason") or a.get("error") for a in along]
    return {
        "smooth": not none,
        "reason": next((r for r in reasons if r), None) if none else None,
        "param_name": fam["param_name"],
        "param_units": fam.get("param_units", "SI"),
        "model": fam["model"],
        "gait": gait.kind,
        "along": along,
        "transitions": transitions(along),
    }
