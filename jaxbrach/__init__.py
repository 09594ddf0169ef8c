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
    "MODELS": "_builders",
    "arm_link": "_builders",
    "custom_chain": "_builders",
    "five_link": "_builders",
    "forearm_link": "_builders",
    "get_model": "_builders",
    "point_mass_model": "_builders",
    "rigid_body": "_builders",
    "three_link": "_builders",
    "torso_link": "_builders",
    "two_link": "_builders",
    "upper_arm_link": "_builders",
    "Chain": "_model",
    "Link": "_segments",
    "cylinder": "_segments",
    "glue": "_segments",
    "massless": "_segments",
    "point_mass": "_segments",
    "segment": "_segments",
    "SEGMENTS": "_segments",
    "Integrator": "_phases",
    "Gait": "_shooting",
    "Newton": "_solve",
    "RESULTS": "_solve",
    "Solution": "_solve",
    "solve": "_solve",
    "jacobian": "_solve",
    "residual": "_shooting",
    "shooting_residual": "_shooting",
    "result_name": "_solve",
    "simulate_strides": "_stride",
    "StrideRecord": "_stride",
    "solution_report": "_report",
    "save_solution": "_io",
    "load_solution": "_io",
    "condition_labels": "_symmetry",
    "enable_compilation_cache": "_cache",
    "search": "_search",
    "batch_newton": "_search",
    "SearchSettings": "_search",
    "energy_phase_grid": "_search",
    "box_sample": "_search",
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
