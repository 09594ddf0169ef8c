"""jaxbrach: collisionless periodic brachiation gaits by differentiable shooting in JAX.

Importing jaxbrach switches JAX to float64 (`jax_enable_x64`).  The public names
below are loaded lazily, so that `jaxbrach --help` is quick and the command line
can configure equinox before it is imported.
"""

import importlib
import os as _os
import sys as _sys

# jaxbrach reports every failure as a result code, so equinox's runtime checks are switched
# to NaN mode unless you chose otherwise (set EQX_ON_ERROR before importing jaxbrach).  With
# the default ("raise") every check is a host callback: batched searches run ~3x slower and
# compiled programs cannot go into JAX's persistent compilation cache.
if "equinox" not in _sys.modules:
    _os.environ.setdefault("EQX_ON_ERROR", "nan")

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

_EXPORTS = {
    "MODELS": "model.builders",
    "arm_link": "model.builders",
    "custom_chain": "model.builders",
    "five_link": "model.builders",
    "forearm_link": "model.builders",
    "get_model": "model.builders",
    "point_mass_model": "model.builders",
    "rigid_body": "model.builders",
    "three_link": "model.builders",
    "torso_link": "model.builders",
    "two_link": "model.builders",
    "upper_arm_link": "model.builders",
    "Chain": "model.chain",
    "Link": "model.segments",
    "cylinder": "model.segments",
    "glue": "model.segments",
    "massless": "model.segments",
    "point_mass": "model.segments",
    "segment": "model.segments",
    "SEGMENTS": "model.segments",
    "Integrator": "hybrid.phases",
    "Gait": "gait.shooting",
    "Newton": "solver.solve",
    "RESULTS": "solver.solve",
    "Solution": "solver.solve",
    "solve": "solver.solve",
    "jacobian": "solver.solve",
    "residual": "gait.shooting",
    "shooting_residual": "gait.shooting",
    "result_name": "solver.solve",
    "simulate_strides": "analysis.stride",
    "StrideRecord": "analysis.stride",
    "solution_report": "analysis.report",
    "save_solution": "files.solution",
    "load_solution": "files.solution",
    "condition_labels": "gait.symmetry",
    "enable_compilation_cache": "infra.cache",
    "search": "searcher",
    "batch_newton": "searcher",
    "SearchSettings": "searcher",
    "energy_phase_grid": "searcher",
    "box_sample": "searcher",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'jaxbrach' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
