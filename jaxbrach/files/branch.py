"""Branch files: a followed family as `jaxbrach continue --json` writes it (or
`jaxbrach.Family.to_dict()` gives it), read back as its points' models, rates and release.

The branch object stores, per point, `param` (user units: release in degrees), `rates`, a
ricochet point's `release_deg` and the named-parameter unknowns (`parameters`); the family
its model's name and start parameters (`parameters`) and gait.  Each point's model is the
embedded model with the family's parameters, then the point's, put in.
"""

from __future__ import annotations

import math

from ..gait.gaits import Gait
from ..model.builders import MODELS, get_model
from ..model.chain import Chain


def branch_family(doc) -> dict:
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
    fam = branch_family(doc)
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
            (
                float(p["param"]),
                model,
                [float(r) for r in rates],
                math.radians(rel) if gait.ricochet else None,
            )
        )
    return fam, gait, out
