"""A model's link table (what `jaxbrach params` prints) without jax.

`jaxbrach params` is a lookup; importing jax alone costs about half a second, so the table
is computed here from the builders' links (`builders.build_arguments`) with the same
parameter arithmetic the model uses (`parameters.state_links`), in NumPy float64.  The
numbers are the `Chain`'s to the last bit (tests/test_cli.py,
`test_params_table_is_the_models_to_the_bit`, compares every embedded model).
"""

from __future__ import annotations

import numpy as np

from .builders import build_arguments
from .parameters import FIELDS, check_names, state_links, structure_from_links, validate


def link_table(name: str, values: dict | None = None) -> dict:
    """The link table of the embedded model `name` with some named parameters replaced.

    Returns:
        {"model", "total_mass", "links": [{"name", "length", "mass", "com", "inertia"}],
        "shoulder_mass" (where it is nonzero), "parameters"} in SI units, the links in
        state order (support arm from the hand, swing arm, torso).

    Raises:
        ValueError: an unknown model or parameter name, or an invalid value (as
            `get_model`).
    """
    model_name, arm, kwargs = build_arguments(name)
    structure, params, _ = structure_from_links(arm, **kwargs)
    if values:
        check_names(structure, values, model_name)
        params = {**params, **{k: float(v) for k, v in values.items()}}
    validate(structure, params)
    params = {k: np.float64(params[k]) for k in structure.names()}  # float64 arithmetic
    links, ms = state_links(structure, params)
    rows = [
        {"name": label, **{f: float(x) for f, x in zip(FIELDS, lk)}}
        for label, lk in zip(structure.link_names(), links)
    ]
    masses = np.array([row["mass"] for row in rows])
    out = {"model": model_name, "total_mass": float(np.sum(masses) + ms), "links": rows}
    if float(ms):
        out["shoulder_mass"] = float(ms)
    out["parameters"] = {k: float(params[k]) for k in structure.names()}
    return out
