"""Floquet multipliers along a followed family (a `jaxbrach continue --json` object).

The branch object stores, per point, `param` (user units: release in degrees), `rates`, a
ricochet point's `release_deg` and the named-parameter unknowns (`parameters`); the family
its model's name and start parameters (`parameters`) and gait.  Each point's model is the
embedded model with the family's parameters, then the point's, put in.
"""

from __future__ import annotations

import math

import numpy as np

from ..gait.gaits import Gait
from ..model.builders import MODELS, get_model
from ..model.chain import Chain
from .floquet import Floquet, floquet


def _family(doc) -> dict:
    """The one family of a `continue --json` object (ValueError if it is none)."""
    if isinstance(doc, dict) and isinstance(doc.get("families"), list):
        if len(doc["families"]) != 1:
            raise ValueError(f"holds {len(doc['families'])} families; pass a single family's")
        doc = doc["families"][0]
    if not isinstance(doc, dict) or not isinstance(doc.get("branch"), list):
        raise ValueError("is not a branch file (a `jaxbrach continue --json` output): no branch")
    for key in ("model", "gait", "param_name"):
        if not isinstance(doc.get(key), str):
            raise ValueError(f"is not a branch file: no {key!r}")
    if doc["model"] not in MODELS:
        raise ValueError(f"model {doc['model']!r} is not an embedded model ({', '.join(MODELS)})")
    if not doc["branch"]:
        raise ValueError("has an empty branch (the family did not start)")
    return doc


def branch_points(doc) -> tuple[dict, Gait, list[tuple[float, Chain, list, float | None]]]:
    """(family object, gait, [(param, model, rates, release rad or None), ...]).

    Raises:
        ValueError: not a branch object, or a point without its rates / release.
    """
    fam = _family(doc)
    gait = Gait(fam["gait"], crossing=int((fam.get("final") or {}).get("crossing") or 1))
    try:
        base = get_model(fam["model"], fam.get("parameters") or None)
    except ValueError as e:
        raise ValueError(f"its parameters do not build {fam['model']}: {e}") from None
    out = []
    for i, p in enumerate(fam["branch"]):
        rates = p.get("rates") if isinstance(p, dict) else None
        if not isinstance(rates, list) or len(rates) != base.n:
            raise ValueError(f"point {i + 1} has no {base.n} rates")
        if not isinstance(p.get("param"), int | float):
            raise ValueError(f"point {i + 1} has no param")
        rel = p.get("release_deg")
        if gait.ricochet and not isinstance(rel, int | float):
            raise ValueError(f"point {i + 1} of a ricochet family has no release_deg")
        model = base.replace(p["parameters"]) if isinstance(p.get("parameters"), dict) else base
        out.append(
            (float(p["param"]), model, [float(r) for r in rates],
             math.radians(rel) if gait.ricochet else None)
        )  # fmt: skip
    return fam, gait, out


def _entry(param, rates, release, f: Floquet | None, error: str | None) -> dict:
    out = {"param": param, "rates": rates}
    if release is not None:
        out["release_deg"] = math.degrees(release)
    if f is None:
        return out | {"multipliers": None, "kind": None, "error": error}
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
    -1 the pair passes through; otherwise at the midpoint."""
    out = []
    pts = [a for a in along if a.get("kind") is not None]
    for a, b in zip(pts, pts[1:], strict=False):
        if a["kind"] == b["kind"]:
            continue
        est, at = 0.5 * (a["param"] + b["param"]), None
        ha, hb = a.get("half_trace"), b.get("half_trace")
        symplectic = all(q["det"] is not None and abs(q["det"] - 1.0) < 1e-6 for q in (a, b))
        if ha is not None and hb is not None and symplectic:
            ga, gb = abs(ha) - 1.0, abs(hb) - 1.0
            if ga != gb and ga * gb <= 0:
                est = a["param"] + (b["param"] - a["param"]) * ga / (ga - gb)
            at = 1.0 if (ha + hb) > 0 else -1.0
        out.append(
            {"from": a["kind"], "to": b["kind"], "between": [a["param"], b["param"]],
             "param": est, "at": at}
        )  # fmt: skip
    return out


def floquet_along(doc, *, fd: bool = True, on_point=None) -> dict:
    """Multipliers at every point of the family in `doc` (a `continue --json` object).

    Arguments:
        doc: the branch document (`jaxbrach continue ... --json`, or one of its
            `families`).
        fd: also measure each Jacobian by central differences (`floquet`).
        on_point: called as on_point(i, n) after the i-th of n points (progress).

    Returns:
        A dict: "param_name", "param_units", "model", "gait", "along" (one entry per
        point: param, multipliers, kind, ...) and "transitions" (`transitions`: where
        the kind changes).  A point the stride map does not bring back gets kind None
        and its `error`.

    Raises:
        ValueError: `doc` is not a branch object (`branch_points`).
    """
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
    return {
        "param_name": fam["param_name"],
        "param_units": fam.get("param_units", "SI"),
        "model": fam["model"],
        "gait": gait.kind,
        "along": along,
        "transitions": transitions(along),
    }
