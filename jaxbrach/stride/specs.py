"""Perturbation specs read into the perturbations of `stride.perturb`: `energy=REL` or
`rate=I:DELTA`, and grid axes `energy=LO:HI:N` or `rate=I:LO:HI:N` (docs/json.md,
"simulate").  The command line's `--perturb` and `--grid` and Python's `jb.simulate(...,
perturb=...)` and `jb.simulate_grid(..., grid=...)` read the same texts; a message names
the flag (`--perturb 'x'`) or the argument (`perturb='x'`) it came from."""

from __future__ import annotations

import math

import numpy as np

from .perturb import (
    GridAxis,
    Perturbation,
    check_energy,
    energy_perturbation,
    rate_perturbation,
)

PERTURB_FORMS = "energy=REL (REL > -1) or rate=I:DELTA (I a 1-based rate index)"
GRID_FORMS = "energy=LO:HI:N or rate=I:LO:HI:N (N >= 1 points)"


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{what} must be finite, got {text!r}")
    return v


def _index(text: str, n: int, what: str) -> int:
    try:
        i = int(text)
    except ValueError:
        raise ValueError(f"{what}: the rate index must be an integer, got {text!r}") from None
    if not 1 <= i <= n:
        raise ValueError(f"{what}: rate index {i} out of range: this model has rates 1..{n}")
    return i


def _what(name: str, text: str) -> str:
    """How a message names the spec: `--perturb 'x'` (a flag) or `perturb='x'` (Python)."""
    return f"{name} {text!r}" if name.startswith("--") else f"{name}={text!r}"


def parse_perturbation(text: str, n: int, name: str = "--perturb") -> Perturbation:
    """One perturbation spec for a model with `n` rates; `name`: the flag or argument it
    came from, for messages.

    Raises:
        ValueError: a malformed spec (one line saying what is expected)."""
    kind, eq, value = text.partition("=")
    what = _what(name, text)
    if kind == "energy" and eq:
        return energy_perturbation(check_energy(_number(value, what), what))
    if kind == "rate" and eq:
        parts = value.split(":")
        if len(parts) != 2:
            raise ValueError(f"{what}: rate takes rate=I:DELTA")
        return rate_perturbation(_index(parts[0], n, what), _number(parts[1], what), n)
    raise ValueError(f"{what}: expected {PERTURB_FORMS}")


def parse_grid_axis(text: str, n: int, name: str = "--grid") -> GridAxis:
    """One grid-axis spec: energy=LO:HI:N or rate=I:LO:HI:N; `name` as in
    `parse_perturbation`.

    Raises:
        ValueError: a malformed spec."""
    kind, eq, value = text.partition("=")
    what = _what(name, text)
    parts = value.split(":")
    if not eq or kind not in ("energy", "rate") or len(parts) != (3 if kind == "energy" else 4):
        raise ValueError(f"{what}: expected {GRID_FORMS}")
    index = _index(parts[0], n, what) if kind == "rate" else None
    lo, hi = (_number(p, what) for p in parts[-3:-1])
    try:
        count = int(parts[-1])
    except ValueError:
        raise ValueError(f"{what}: N must be an integer, got {parts[-1]!r}") from None
    if count < 1:
        raise ValueError(f"{what}: N must be >= 1, got {count}")
    if kind == "energy":
        check_energy(min(lo, hi), what)
    values = tuple(float(v) for v in np.linspace(lo, hi, count))
    return GridAxis(kind, index, values)
