"""A gait simulated stride after stride on the compiled stride map (`stride_map`)."""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from ..gait.shooting import Gait, initial_state
from ..hybrid.phases import Integrator
from ..model.chain import Chain
from .stride_map import STATUS_NAMES, STATUS_OK, StrideSettings, stride_map

PERIODIC_TOL = 1e-7  # a stride repeats the gait when its state is this close (max-abs)

# Per-stride keys, in the order the CLI prints them (CLI.md's first, then extras).
STRIDE_KEYS = (
    "energy",
    "energy_lost",
    "catch_speed",
    "catch_time",
    "stride_length",
    "periodicity_error",
    "missed",
    "fell",
    "caught",
    "catch_height",
    "clearance",
    "stride_time",
    "energy_jump",
    "hold",
    "status",
)


@dataclasses.dataclass
class Simulation:
    """Strides of a simulated gait: `strides` (one dict per stride, `STRIDE_KEYS`),
    `outcome` ("periodic", "missed", "fell", "bounded" or "failed"), `ok` (every stride's
    integration succeeded), `y0` (the gait's start state)."""

    strides: list
    outcome: str
    ok: bool
    y0: np.ndarray

    @property
    def result(self) -> str:
        if self.ok:
            return "simulated"
        bad = next(s["status"] for s in self.strides if s["status"] != "successful")
        return f"integration failed: {bad}"


def _state_error(model: Chain, y, y0) -> float:
    n = model.n
    d = np.asarray(y) - np.asarray(y0)
    d[:n] = d[:n] - 2 * np.pi * np.round(d[:n] / (2 * np.pi))
    return float(np.max(np.abs(d)))


def classify(strides: list, ok: bool) -> str:
    """The outcome (CLI.md): "periodic" (every stride's periodicity error <= 1e-7), "fell",
    else "bounded" (no energy is lost yet: catches are not plastic); a missed catch is a
    per-stride flag (`missed`), not an outcome.  "failed" (exit 1) when the integration
    failed -- not one of CLI.md's outcomes, which all assume a simulation that ran."""
    if not ok:
        return "failed"
    if any(s["fell"] for s in strides):
        return "fell"
    if all(s["periodicity_error"] <= PERIODIC_TOL for s in strides):
        return "periodic"
    return "bounded"


def simulate_gait(
    model: Chain,
    gait: Gait,
    rates,
    release: float | None = None,
    strides: int = 3,
    y0=None,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
) -> Simulation:
    """Simulate `strides` strides of a gait from its mid-swing start (all angles 0, `rates`),
    or from `y0` (a perturbed start); `release` is theta_rel (rad) for ricochet.

    Each stride's `periodicity_error` is measured against the gait's start state; the
    simulation stops at a fall or a failed integration (a miss goes on: the support hand
    still holds)."""
    n = model.n
    rates = np.asarray(rates, float)
    if rates.shape != (n,):
        raise ValueError(f"{model.name} needs {n} rates, got {rates.shape[0]}")
    if gait.ricochet and release is None:
        raise ValueError("a ricochet gait needs its release angle")
    ref = np.asarray(initial_state(model, rates))
    y = ref if y0 is None else np.asarray(y0, float)
    hold, out, ok = 0.0, [], True
    for _ in range(strides):
        r = stride_map(
            model,
            y,
            hold,
            ricochet=gait.ricochet,
            release=release if gait.ricochet else 0.0,
            settings=settings,
            integ=integ,
        )
        r = jax.tree_util.tree_map(np.asarray, r)
        status = int(r.status)
        rec = {k: float(getattr(r, k)) for k in STRIDE_KEYS if k not in ("status", "hold")}
        for k in ("missed", "fell", "caught"):
            rec[k] = bool(getattr(r, k))
        rec["hold"] = float(r.hold)
        rec["status"] = STATUS_NAMES[status]
        if status == STATUS_OK and not rec["fell"]:
            rec["periodicity_error"] = _state_error(model, r.y, ref)
        out.append(rec)
        if status != STATUS_OK:
            ok = False
            break
        if rec["fell"]:
            break
        y, hold = r.y, float(r.hold)
    return Simulation(out, classify(out, ok), ok, ref)


def finite_or_none(x):
    """JSON-ready: non-finite floats as None."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
