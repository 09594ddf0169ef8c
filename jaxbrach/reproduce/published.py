"""The published gaits, in one table: the rates as printed (their digits count), the release
angles, and how many digits of a found gait agree with them.  `jaxbrach reproduce` solves
each from a 3-digit guess; the tests take their reference values from here."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class Published:
    """One published gait: the printed rates as strings (their digits count)."""

    model: str
    gait: str
    rates: tuple[str, ...]
    release_deg: float | None = None
    fix_rates: tuple[int, ...] = ()
    rough: bool = False  # a rough reading (five-link): compare to its own digits only
    note: str = ""

    @property
    def values(self) -> list[float]:
        return [float(r) for r in self.rates]

    def guess(self) -> list[float]:
        """3 significant digits of the published rates (fixed rates kept exact)."""
        return [v if i in self.fix_rates else float(f"{v:.3g}") for i, v in enumerate(self.values)]


PUBLISHED: tuple[Published, ...] = (
    Published(
        "point-mass",
        "continuous",
        ("5.0",),
        fix_rates=(0,),
        note="closed form: pendulum arc to rest",
    ),
    Published(
        "point-mass",
        "ricochet",
        ("7.0",),
        release_deg=45.0,
        fix_rates=(0,),
        note="closed form: arc + parabola to the apex",
    ),
    Published("rigid-body", "continuous", ("9", "-8.94693865402"), fix_rates=(0,)),
    Published("two-link", "continuous", ("1.5505189108055", "11.733043896405")),
    Published(
        "three-link",
        "ricochet",
        ("9.991543419533", "3.500844111575", "-6.919968841782"),
        release_deg=20.0,
        note="published digits ~1e-6 from the root (docs/published-gaits.md)",
    ),
    Published(
        "five-link",
        "ricochet",
        ("13.7", "-2.48", "7.93", "-1.70", "-5.64"),
        release_deg=22.3,
        rough=True,
        note="published as a rough reading",
    ),
)


def significant_digits(text: str) -> int:
    digits = text.lstrip("+-").replace(".", "").lstrip("0")
    return max(len(digits), 1)


def digits_matched(found, published: Published) -> int:
    """Leading significant digits in which found and published rates agree (min over rates),
    capped at the digits printed."""
    out = []
    for i, (x, text) in enumerate(zip(found, published.rates)):
        if i in published.fix_rates:  # held at the published value, not solved for
            continue
        p = float(text)
        cap = significant_digits(text)
        err = abs(x - p) / abs(p)
        out.append(cap if err == 0 else max(0, min(cap, math.floor(-math.log10(err)))))
    return min(out) if out else 16


def digits_between(a, b) -> int:
    """Significant digits in which two vectors agree (min over entries)."""
    out = []
    for x, y in zip(a, b):
        err = abs(x - y) / max(abs(y), 1e-300)
        out.append(16 if err == 0 else max(0, min(16, math.floor(-math.log10(err)))))
    return min(out)


def published(model: str, gait: str) -> Published:
    """The published gait of `model` ("two-link", ...) and `gait` ("continuous" or
    "ricochet"); KeyError naming the published ones if there is none."""
    for pub in PUBLISHED:
        if (pub.model, pub.gait) == (model, gait):
            return pub
    known = ", ".join(f"{p.model} {p.gait}" for p in PUBLISHED)
    raise KeyError(f"no published {model} {gait} gait; published: {known}")


def published_rates(model: str, gait: str) -> np.ndarray:
    """The published mid-swing rates (1/s, float64) of `published(model, gait)`."""
    return np.asarray(published(model, gait).values, dtype=float)
