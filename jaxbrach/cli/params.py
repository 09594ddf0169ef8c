"""`jaxbrach params`: a model's parameters."""

from __future__ import annotations

from .common import (
    EXIT_OK,
    BadInput,
    add_set_arg,
    emit,
    parse_sets,
)


def cmd_params(args) -> int:
    from ..model.table import link_table  # no jax: a lookup should not wait for it

    try:
        obj = link_table(args.model, parse_sets(args.set))
    except ValueError as e:
        raise BadInput(str(e)) from None
    links = obj["links"]
    lines = [f"{obj['model']}: total mass {obj['total_mass']:.15g} kg"]
    lines.append(
        f"  {'link':<20} {'length (m)':>11} {'mass (kg)':>19} {'com (m)':>19} "
        f"{'inertia (kg m^2)':>22}"
    )
    for lk in links:
        lines.append(
            f"  {lk['name']:<20} {lk['length']:>11.6g} {lk['mass']:>19.16g} "
            f"{lk['com']:>19.16g} {lk['inertia']:>22.16g}"
        )
    if "shoulder_mass" in obj:
        lines.append(f"  point mass at the shoulder: {obj['shoulder_mass']:.16g} kg")
    lines.append(
        "  com: from the link's shoulder-side end (the elbow for forearms); "
        "inertia about the link's COM"
    )
    lines.append("  parameters (--set NAME=VALUE):")
    lines += [f"    {k:<18} {v:.16g}" for k, v in obj["parameters"].items()]
    emit(obj, args.json, "\n".join(lines))
    return EXIT_OK


def add_parser(sub) -> None:
    """Register `jaxbrach params`."""
    from .names import MODEL_NAMES as MODELS

    sp = sub.add_parser(
        "params",
        help="print a model's derived parameters",
        description="Print the derived link parameters of a model.",
    )
    sp.add_argument("model", metavar="MODEL", help="one of: " + ", ".join(MODELS))
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    add_set_arg(sp)
    sp.set_defaults(func=cmd_params, uses_jax=False)
