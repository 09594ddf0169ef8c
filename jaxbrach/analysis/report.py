"""What a solve reports: the solution plus its verification, as plain data."""

from __future__ import annotations

import math

import numpy as np

from ..gait.shooting import Gait
from ..model.chain import Chain
from ..solver.solve import RESULTS, Solution
from .stride import StrideRecord, simulate_strides


def verify(model: Chain, gait: Gait, sol: Solution, strides: int = 3) -> StrideRecord:
    """Simulate `strides` strides of a solved gait through the hand swap."""
    return simulate_strides(
        model, gait, sol.params, float(sol.half.t_release), float(sol.half.t_section), strides
    )


def solution_report(model: Chain, gait: Gait, sol: Solution, strides: int = 3) -> dict:
    """The CLI's solve-style JSON object (CLI.md keys, SI units, release in degrees).

    Verification metrics are filled in only for a converged solution (else null).
    """
    p = np.asarray(sol.params)
    converged = bool(sol.converged)
    out = {
        "model": model.name,
        "gait": gait.kind,
        "release_deg": math.degrees(float(p[model.n])) if gait.ricochet else None,
        "crossing": gait.crossing if not gait.ricochet else None,
        "rates": [float(x) for x in p[: model.n]],
        "converged": converged,
        "result": "converged" if converged else RESULTS[sol.result],
        "residual": float(sol.residual_max),
        "iterations": int(sol.iterations),
        "section_time": float(sol.half.t_section),
        "release_time": float(sol.half.t_release) if gait.ricochet else None,
        "parameters": model.parameters(),
    }
    keys = (
        "stride_period",
        "stride_length",
        "energy",
        "energy_drift",
        "catch_speed",
        "catch_height",
        "periodicity_error",
        "max_hand_height",
    )
    if converged:
        rec = verify(model, gait, sol, strides)
        m = rec.metrics()
        out.update({k: m[k] for k in keys})
        out["strides_simulated"] = strides
        out["periodicity_errors"] = rec.state_errors
    else:
        out.update({k: None for k in keys})
    return out


def record_from_solution(
    model: Chain, gait: Gait, doc: dict, strides: int = 3, samples: int = 65
) -> StrideRecord:
    """Simulate the strides of a saved solution (rates and release as saved; no Newton)."""
    import jax.numpy as jnp

    from ..gait.shooting import shooting_residual
    from ..hybrid.phases import Integrator

    rates = [float(r) for r in doc["rates"]]
    if len(rates) != model.n:
        raise ValueError(f"solution file has {len(rates)} rates, {model.name} needs {model.n}")
    params = rates + ([math.radians(float(doc["release_deg"]))] if gait.ricochet else [])
    anon = model.anonymous().with_known_compliance()
    _, hs = shooting_residual(anon, gait, jnp.asarray(params), Integrator())
    if hs.status != RESULTS.successful:
        raise ValueError("the saved gait does not reach its section: is the file a solution?")
    return simulate_strides(
        model, gait, params, float(hs.t_release), float(hs.t_section), strides, samples=samples
    )
