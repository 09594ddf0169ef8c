"""Perturbations of a gait's mid-swing start (`simulate --perturb` / `--grid`, whose specs
`stride/specs.py` reads; docs/json.md).

`energy=REL` scales the rates so that the kinetic energy changes by the relative amount REL:
the start has all angles 0, so the potential energy is fixed and the kinetic energy,
quadratic in the rates, scales as the square of the factor: rates * sqrt(1 + REL).
`rate=I:DELTA` adds DELTA (1/s) to rate I (1-based, in the link order of docs/physics.md).  Several
combine into one start: the energy factors multiply (applied to the gait's rates), then the
deltas are added (so the order of the specs does not matter).  A grid is the Cartesian
product of axes `energy=LO:HI:N` and `rate=I:LO:HI:N`, each point combined with the fixed
perturbations.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from ..model.chain import Chain


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """A start-state perturbation: `energy` (relative kinetic-energy change of the energy
    specs, combined), `deltas` (1/s added to each rate; empty: none) and `specs` (the
    canonical spec strings it was made of)."""

    energy: float = 0.0
    deltas: tuple[float, ...] = ()
    specs: tuple[str, ...] = ()

    def combine(self, other: Perturbation) -> Perturbation:
        n = max(len(self.deltas), len(other.deltas))
        a = np.zeros(n)
        a[: len(self.deltas)] += self.deltas
        a[: len(other.deltas)] += other.deltas
        energy = (1.0 + self.energy) * (1.0 + other.energy) - 1.0  # the factors multiply
        energy = other.energy if self.energy == 0 else self.energy if other.energy == 0 else energy
        return Perturbation(energy, tuple(float(x) for x in a), self.specs + other.specs)

    def rates(self, rates) -> np.ndarray:
        """The perturbed rates: sqrt(1 + energy) * rates + deltas."""
        rates = np.asarray(rates, float)
        out = math.sqrt(1.0 + self.energy) * rates
        out[: len(self.deltas)] += self.deltas
        return out

    def start(self, model: Chain, rates) -> np.ndarray:
        """The perturbed mid-swing start state (all angles 0)."""
        return np.concatenate([np.zeros(model.n), self.rates(rates)])

    def to_dict(self) -> dict:
        return {"spec": list(self.specs), "energy": self.energy, "rate_deltas": list(self.deltas)}

    def label(self, digits: int = 4) -> str:
        """A short readable form ("energy=+0.001 rate=2:-0.25"; "none")."""
        parts = [f"energy={self.energy:+.{digits}g}"] if self.energy else []
        parts += [f"rate={i}:{d:+.{digits}g}" for i, d in enumerate(self.deltas, 1) if d]
        return " ".join(parts) or "none"


def check_energy(v: float, what: str) -> float:
    """`v` itself when it is a relative kinetic-energy change the rates can take (> -1);
    ValueError (naming `what`) otherwise."""
    if not v > -1.0:
        raise ValueError(f"{what}: the relative energy change must be > -1, got {v}")
    return v


def energy_perturbation(rel: float) -> Perturbation:
    return Perturbation(energy=rel, specs=(f"energy={rel!r}",))


def rate_perturbation(i: int, delta: float, n: int) -> Perturbation:
    d = [0.0] * n
    d[i - 1] = delta
    return Perturbation(deltas=tuple(d), specs=(f"rate={i}:{delta!r}",))


@dataclasses.dataclass(frozen=True)
class GridAxis:
    """One grid dimension: `kind` "energy" or "rate", `index` (1-based rate index; None for
    energy) and its `values` (evenly spaced, LO to HI)."""

    kind: str
    index: int | None
    values: tuple[float, ...]

    @property
    def name(self) -> str:
        return "energy" if self.kind == "energy" else f"rate {self.index}"

    @property
    def label(self) -> str:
        if self.kind == "energy":
            return "relative kinetic-energy change"
        return f"rate {self.index} change (1/s)"

    def perturbation(self, v: float, n: int) -> Perturbation:
        if self.kind == "energy":
            return energy_perturbation(v)
        return rate_perturbation(self.index, v, n)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "index": self.index,
            "values": list(self.values),
        }


def grid_perturbations(
    axes: list[GridAxis], n: int, base: Perturbation | None = None, name: str = "--grid"
) -> list[Perturbation]:
    """The Cartesian product of the axes (the first axis slowest, C order), each point
    combined with `base`; `name`: the flag or argument the axes came from, for messages.

    Raises:
        ValueError: an axis given twice."""
    names = [a.name for a in axes]
    dup = next((x for x in names if names.count(x) > 1), None)
    if dup is not None:
        raise ValueError(f"{name}: {dup} given twice (one axis per quantity)")
    base = base if base is not None else Perturbation()
    out = []
    for point in itertools.product(*(a.values for a in axes)):
        p = base
        for a, v in zip(axes, point, strict=True):
            p = p.combine(a.perturbation(v, n))
        out.append(p)
    return out
