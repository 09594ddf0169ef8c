"""What a solve reports: the solution plus its verification, as plain data."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..gait.gaits import Gait
from ..model.chain import Chain
from ..solver.solve import RESULTS, Solution, result_name
from ..stride.reconstruct import StrideRecord, simulate_strides
from .verify import verification, violations

GAIT_RESIDUAL = 1e-6  # a saved gait's symmetry residual (max-abs, SI) drawn without a solve


def sampled_stride(model: Chain, gait: Gait, sol: Solution) -> StrideRecord:
    """One sampled stride of a solved gait (the descriptors' and pictures' samples; the
    verification is `judge.verify.verify_gait`'s, on the JAX stride map)."""
    return simulate_strides(
        model, gait, sol.params, float(sol.half.t_release), float(sol.half.t_section), 1
    )


def preload_report(model: Chain, gait: Gait) -> None:
    """Have the programs of `solution_report` loaded on a background thread while the
    caller solves (`infra.stored.preload`): the verification's stride map (where it
    follows the gait), the sampled stride's programs and the descriptors' mass matrix."""
    from ..model.compliance import preload_mid_swing_mass_matrix
    from ..stride.map import StrideSettings, preload_stride_map
    from ..stride.reconstruct import preload_sampled_stride
    from .verify import on_the_stride_map

    if on_the_stride_map(gait):
        preload_stride_map(model, StrideSettings(release_side=1.0))  # `verify_gait`'s
    preload_sampled_stride(model, gait)
    preload_mid_swing_mass_matrix(model)


def report(sol: Solution, strides: int = 3) -> dict:
    """`solution_report` of a `Solution` from `jaxbrach.solve`, which knows its model and gait.

    Arguments:
        sol: a `Solution` (not a batch).
        strides: strides of the JAX stride map that verify it (`verify_gait`).

    Returns:
        The report dict (`solution_report`).

    Raises:
        ValueError: a Solution that does not know its model (from `solve_problem`), or a
            batch.
    """
    if not isinstance(sol, Solution):
        what = type(sol).__name__
        hint = (
            ": a family's gaits are its branch's points; its zero-flight end gait is "
            "family.end_gait (a Solution)"
            if what == "Family"
            else ""
        )
        raise TypeError(f"report takes a Solution of jaxbrach.solve, got {what}{hint}")
    if sol.model is None or sol.gait is None:
        raise ValueError(
            "this Solution does not know its model and gait (it came from solve_problem); "
            "use jaxbrach.solution_report(model, gait, sol)"
        )
    return solution_report(sol.model, sol.gait, sol, strides)


def save_solution(path, solution, gait=None, report=None, strides: int = 3) -> str:
    """Write a solution file (`jaxbrach solve --save`'s): `save_solution(path, sol)` of a
    `Solution` from `jaxbrach.solve` (its report computed: `solution_report`), or
    `save_solution(path, model, gait, report)` with the report dict (or the Solution) given.

    Arguments:
        path: the file to write (atomically: a reader never sees half a file).
        solution: a `Solution`, or the model (then `gait` and `report` follow).
        gait: the gait (or its kind), with a model.
        report: the gait's `solution_report` dict, or its `Solution`.
        strides: strides that verify a Solution whose report is computed here.

    Returns:
        The path written.

    Raises:
        TypeError: a model without its gait and report, or a Solution with them.
        ValueError: a Solution of another model or gait.
    """
    from ..files.solution import save_solution as save_report
    from ..gait.inputs import as_gait, as_model

    if isinstance(solution, Solution):
        if gait is not None or report is not None:
            raise TypeError("save_solution(path, sol): a Solution brings its model and gait")
        model, gait = solution.model, solution.gait
        if model is None or gait is None:
            raise ValueError(
                "this Solution does not know its model and gait (it came from solve_problem): "
                "use save_solution(path, model, gait, sol)"
            )
        report = solution_report(model, gait, solution, strides)
    else:
        if gait is None or report is None:
            raise TypeError(
                "save_solution takes (path, sol) of a Solution from jaxbrach.solve, or "
                "(path, model, gait, report) with report = jaxbrach.solution_report(...)"
            )
        model, gait = as_model(solution), as_gait(gait)
        if isinstance(report, Solution):
            report = solution_report(model, gait, report, strides)
        elif not isinstance(report, dict):
            raise TypeError(
                f"report must be a solution_report dict or a Solution, got {type(report).__name__}"
            )
    return save_report(path, model, gait, report)


def _check_match(model: Chain, gait: Gait, sol: Solution) -> None:
    """Refuse a report with a model or gait that is not the solution's."""
    if np.ndim(sol.params) != 1:
        raise ValueError(
            "solution_report takes one solution, not a batch: report sol[i] for i in range(len("
            "sol)) with jax.tree.map(lambda x: x[i], sol)"
        )
    if sol.gait is not None and sol.gait != gait:
        raise ValueError(f"the solution is a {sol.gait} gait, not {gait}: pass gait=sol.gait")
    if sol.model is not None and (sol.model.name, sol.model.n) != (model.name, model.n):
        raise ValueError(
            f"the solution is of the {sol.model.name} model, not {model.name}: pass "
            "model=sol.model (or use jaxbrach.report(sol))"
        )
    if np.shape(sol.params) != (gait.n_params(model),):
        raise ValueError(
            f"the solution has {np.shape(sol.params)[0]} parameters, a {model.name} "
            f"{gait.kind} gait has {gait.n_params(model)}: is it of another model or gait?"
        )


def solution_report(model: Chain | str, gait: Gait | str, sol: Solution, strides: int = 3) -> dict:
    """The CLI's solve-style JSON object (docs/json.md, "solve"; SI units, release in degrees).

    Arguments:
        model, gait: the solution's model and gait (objects or names); refused where they
            are not the solution's.
        sol: a `Solution`.
        strides: strides of the JAX stride map that verify it (`verify_gait`).

    Returns:
        A dict: the keys of docs/json.md, "solve", among them `result_name`, `verified` and
        `violations` (the checks of docs/physics.md that it fails: `judge.verify`), the gibbon
        judgement and the descriptors.  Verification metrics are filled in only for a
        converged solution (else null); a converged solution that fails a check is warned
        about (`RuntimeWarning`).

    Raises:
        ValueError: a model or gait that does not match the solution.
    """
    from ..gait.inputs import as_gait, as_model

    model, gait = as_model(model), as_gait(gait)
    _check_match(model, gait, sol)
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
        "result_name": result_name(sol.result),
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
        # the sampled stride first: its small programs are loaded on this thread while
        # `jaxbrach solve`'s background thread is still loading the stride map's
        # (`preload_report`); the results do not depend on the order
        stride = sampled_stride(model, gait, sol)
        m = verification(model, gait, sol, strides)
        out.update({k: m[k] for k in keys})
        out["strides_simulated"] = strides
        out["periodicity_errors"] = m["state_errors"]
        out["catch_times"] = m["catch_times"]
        out["stride_failure"] = m["stride_failure"]
        out["verified_strides"] = m["verified_strides"]
        out["divergence"] = m["divergence"]
        out["verified_on"] = m["verified_on"]
        from .gibbon import judge_stride  # descriptors, gibbon_like, because, gibbon_score

        out.update(judge_stride(model, gait, stride))
        _verify_and_warn(out)
    else:
        out.update({k: None for k in keys})
        out["verified"] = False
        out["violations"] = [f"did not converge ({out['result_name']})"]
    return out


def _verify_and_warn(out: dict) -> None:
    """Set `verified` and `violations` (the checks of docs/physics.md, `judge.verify`) and warn
    about a converged solution that fails them."""
    out["violations"] = violations(out)
    out["verified"] = not out["violations"]
    if out["violations"]:
        warnings.warn(
            f"the {out['model']} {out['gait']} solution converged but its simulated strides "
            f"do not verify: {'; '.join(out['violations'])}. It is no gait of the model "
            "(a hand above the ceiling would have grabbed it; a drift or a periodicity error "
            "says the gait, crossing or release, is not the one it was solved for)",
            RuntimeWarning,
            stacklevel=3,
        )


def record_from_solution(
    model: Chain, gait: Gait, doc: dict, strides: int = 3, samples: int = 65
) -> StrideRecord:
    """Simulate the strides of a saved solution (rates and release as saved; no Newton).

    Raises:
        NotAGait: the saved rates are not a gait (a ValueError): its half stride does not
            reach its section, or its symmetry residual is above GAIT_RESIDUAL."""
    import jax.numpy as jnp

    from ..gait.shooting import shooting_residual
    from ..hybrid.phases import Integrator
    from ..stride.simulation import NotAGait

    rates = [float(r) for r in doc["rates"]]
    if len(rates) != model.n:
        raise ValueError(f"solution file has {len(rates)} rates, {model.name} needs {model.n}")
    params = rates + ([math.radians(float(doc["release_deg"]))] if gait.ricochet else [])
    anon = model.anonymous().with_known_compliance()
    res, hs = shooting_residual(anon, gait, jnp.asarray(params), Integrator())
    if hs.status != RESULTS.successful:
        raise NotAGait.of(model, gait, "its half stride does not reach its section")
    worst = float(np.max(np.abs(np.asarray(res))))
    if not worst <= GAIT_RESIDUAL:
        why = f"its symmetry residual is {worst:.2g} (a gait: <= {GAIT_RESIDUAL:g})"
        raise NotAGait.of(model, gait, why, residual=worst)
    return simulate_strides(
        model, gait, params, float(hs.t_release), float(hs.t_section), strides, samples=samples
    )
