"""jaxbrach: collisionless periodic brachiation gaits by differentiable shooting in JAX.

Importing jaxbrach switches JAX to float64 (`jax_enable_x64`).  The public names
below are loaded lazily, so that `jaxbrach --help` is quick and the command line
can configure equinox before it is imported.

Importing jaxbrach also switches equinox's runtime checks (`eqx.error_if`, behind every
optimistix and diffrax solve) to NaN mode, unless the environment variable EQX_ON_ERROR is
set (then that choice stands, whatever it is).  jaxbrach reports every failure as a result
code; with equinox's default ("raise") every check is a host callback: batched searches run
~3x slower and compiled programs cannot go into JAX's persistent compilation cache.
equinox (0.13.8) reads EQX_ON_ERROR once, when it is imported, into
`equinox._config.EQX_ON_ERROR`, copied into `equinox._errors.EQX_ON_ERROR`, which every check
reads when it is traced.  So jaxbrach sets the environment variable (for an equinox imported
later, and for subprocesses) and, if equinox is imported already, those module values too:
the mode is the same whichever of the two is imported first.  Only programs traced before
jaxbrach was imported keep the mode they were traced with.
"""

import importlib
import os as _os
import sys as _sys

_EQX_ERROR_MODE = "nan"  # equinox's runtime checks under jaxbrach (see above)


def _set_equinox_error_mode(mode: str) -> None:
    if "EQX_ON_ERROR" in _os.environ:
        return  # the user's explicit choice
    _os.environ["EQX_ON_ERROR"] = mode  # read by an equinox imported later
    if "equinox" not in _sys.modules:
        return
    errors = _sys.modules.get("equinox._errors")
    if errors is None or not hasattr(errors, "EQX_ON_ERROR"):
        import warnings

        warnings.warn(
            f"jaxbrach: cannot set equinox's error mode to {mode!r} (equinox "
            f"{getattr(_sys.modules['equinox'], '__version__', '?')} was imported before "
            "jaxbrach and has no equinox._errors.EQX_ON_ERROR); import jaxbrach first, or "
            f"set EQX_ON_ERROR={mode} in the environment",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    errors.EQX_ON_ERROR = mode  # what every check reads when it is traced
    config = _sys.modules.get("equinox._config")
    if config is not None:
        config.EQX_ON_ERROR = mode  # the same value as the module equinox read it into


_set_equinox_error_mode(_EQX_ERROR_MODE)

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
