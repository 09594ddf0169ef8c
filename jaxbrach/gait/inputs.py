"""What the public functions accept as a model and a gait: an object or its name.

`as_model("two-link")` is `jaxbrach.two_link()`; `as_gait("ricochet")` is
`Gait("ricochet")`.  Anything else is a `TypeError` that says what to pass.
"""

from __future__ import annotations

from ..model.builders import MODELS, get_model
from ..model.chain import Chain
from .gaits import GAITS, Gait


def as_model(model) -> Chain:
    """The model itself, or the embedded model of that name.

    Arguments:
        model: a `Chain` (e.g. `jaxbrach.two_link()`) or a name in `jaxbrach.MODELS`.

    Returns:
        The `Chain`.

    Raises:
        ValueError: an unknown model name (listing the known ones).
        TypeError: anything else.
    """
    if isinstance(model, Chain):
        return model
    if isinstance(model, str):
        return get_model(model)
    raise TypeError(
        f"model must be a jaxbrach model (e.g. jaxbrach.two_link()) or one of the names "
        f"{', '.join(map(repr, MODELS))}; got {type(model).__name__}"
    )


def as_gait(gait, strict: bool = True) -> Gait:
    """The gait itself, or `Gait(name)`; refuses a `crossing` that would be ignored.

    Arguments:
        gait: a `Gait` or one of the names "continuous", "ricochet".
        strict: refuse a ricochet gait released at an angle with `crossing` other than 1
            (False where the crossing has a use: the continuation of a ricochet family
            towards its zero-flight end, released before the crossing-th zero).

    Returns:
        The `Gait`.

    Raises:
        ValueError: an unknown gait name, or a ricochet gait released at an angle with
            `crossing` other than 1 (one release per stride: the crossing would be ignored).
        TypeError: anything else.
    """
    if isinstance(gait, str):
        gait = Gait(gait)
    if not isinstance(gait, Gait):
        raise TypeError(
            f"gait must be a jaxbrach.Gait or one of the names {', '.join(map(repr, GAITS))}; "
            f"got {type(gait).__name__}"
        )
    if strict and gait.ricochet and gait.release_on == "angle" and gait.crossing != 1:
        raise ValueError(
            f"Gait('ricochet', crossing={gait.crossing}): crossing applies to the continuous "
            "gait (and to a ricochet released by rate, release_on='rate'); a ricochet released "
            "at an angle has one release per stride. Drop crossing=, or use "
            "Gait('continuous', crossing=...)"
        )
    return gait
