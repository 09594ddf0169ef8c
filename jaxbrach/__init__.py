"""jaxbrach: collisionless periodic brachiation gaits by differentiable shooting in JAX.

Importing jaxbrach switches JAX to float64 (`jax_enable_x64`; without importing jax: through
the JAX_ENABLE_X64 environment variable when jax is not imported yet).  The public names
below (`_EXPORTS`) are loaded lazily, when first used, so that `jaxbrach --help` is quick
and the command line can configure equinox before it is imported; `import jaxbrach` loads
neither matplotlib nor scipy.  The same names are imported under `TYPE_CHECKING` for IDEs
and type checkers (tests/test_public_api.py keeps the lists equal).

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
from typing import TYPE_CHECKING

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


def _enable_x64() -> None:
    """float64 everywhere: jax's own switch if jax is imported already, else its environment
    variable, which jax reads when it is imported (so that `import jaxbrach` and `jaxbrach
    --help` do not pay jax's 0.5 s import; subprocesses inherit the variable)."""
    jax = _sys.modules.get("jax")
    if jax is not None and hasattr(jax, "config"):
        jax.config.update("jax_enable_x64", True)
    else:
        _os.environ["JAX_ENABLE_X64"] = "1"


_enable_x64()

__version__ = "0.1.0"

# The public names: name -> "module" (the attribute of that name) or "module:attribute",
# modules relative to this package.  The TYPE_CHECKING block and `__all__` below list the
# same names for IDEs and type checkers (tests/test_public_api.py keeps the three equal).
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
    "Structure": "model.parameters",
    "Link": "model.segments",
    "cylinder": "model.segments",
    "glue": "model.segments",
    "massless": "model.segments",
    "point_mass": "model.segments",
    "segment": "model.segments",
    "SEGMENTS": "model.segments",
    "Integrator": "hybrid.phases",
    "precise": "hybrid.phases",
    "condition_labels": "gait.symmetry",
    "Gait": "gait.gaits",
    "residual": "gait.shooting",
    "shooting_residual": "gait.shooting",
    "Newton": "solver.newton",
    "NewtonResult": "solver.newton",
    "newton_solve": "solver.newton",
    "ShootingProblem": "gait.problem",
    "solve_problem": "solver.solve",
    "RESULTS": "hybrid.results",
    "Solution": "solver.solve",
    "jacobian": "solver.solve",
    "result_name": "hybrid.results",
    "solve": "solver.solve",
    "StrideRecord": "stride.reconstruct",
    "simulate_strides": "stride.reconstruct",
    "verify_gait": "judge.verify",
    "WholeStride": "asymmetric.shooting",
    "solve_whole_stride": "asymmetric.newton",
    "search_asymmetric": "asymmetric.search",
    "parameter_study": "continuation.study",
    "ParameterStudy": "continuation.study_result",
    "plot_study": "viz.study",
    "solution_report": "judge.report",
    "gait_descriptors": "judge.descriptors",
    "gibbon_likeness": "judge.gibbon",
    "judge_stride": "judge.gibbon",
    "GIBBON_CRITERIA": "judge.gibbon:CRITERIA",
    "Criterion": "judge.gibbon",
    "plot_gallery": "viz.gallery",
    "report": "judge.report",
    "plot": "viz",
    "RESULT_NAMES": "hybrid.results",
    "load_solution": "files.solution",
    "family_dimension": "stability.family",
    "floquet": "stability.floquet",
    "Floquet": "stability.floquet",
    "floquet_along": "stability.along",
    "catch_speed_fit": "stride.catch_speed",
    "plot_floquet": "viz.floquet",
    "sensitivity": "stability.sensitivity",
    "Sensitivity": "stability.sensitivity",
    "Continuation": "continuation.points",
    "Branch": "continuation.points",
    "Family": "continuation.family",
    "continue_gait": "continuation.run",
    "Homotopy": "continuation.homotopy",
    "homotopy": "continuation.homotopy",
    "plot_branch": "viz.branch",
    "plot_atlas": "viz.branch",
    "save_solution": "files.solution",
    "BatchResult": "searcher.batch",
    "SEARCH_CODES": "searcher.batch:CODES",
    "SearchSettings": "searcher.batch",
    "batch_newton": "searcher.batch",
    "deduplicate": "searcher.dedup",
    "box_sample": "searcher.guesses",
    "energy_phase_grid": "searcher.guesses",
    "mid_swing_kinetic_energy": "searcher.guesses",
    "SearchResult": "searcher.run",
    "search": "searcher.run",
    "animate": "viz.animation",
    "frame_times": "viz.animation",
    "energy_parts": "viz.figures",
    "hand_distance": "viz.figures",
    "plot_hand_distance": "viz.figures",
    "plot_search_map": "viz.figures",
    "plot_snapshots": "viz.figures",
    "plot_summary": "viz.figures",
    "snapshot_times": "viz.figures",
    "Segment": "viz.poses",
    "pose_at": "viz.poses",
    "segments": "viz.poses",
    "enable_compilation_cache": "infra.cache",
}

if TYPE_CHECKING:
    from .asymmetric.newton import solve_whole_stride as solve_whole_stride
    from .asymmetric.search import search_asymmetric as search_asymmetric
    from .asymmetric.shooting import WholeStride as WholeStride
    from .continuation.family import Family as Family
    from .continuation.homotopy import Homotopy as Homotopy
    from .continuation.homotopy import homotopy as homotopy
    from .continuation.points import Branch as Branch
    from .continuation.points import Continuation as Continuation
    from .continuation.run import continue_gait as continue_gait
    from .continuation.study import parameter_study as parameter_study
    from .continuation.study_result import ParameterStudy as ParameterStudy
    from .files.solution import load_solution as load_solution
    from .files.solution import save_solution as save_solution
    from .gait.gaits import Gait as Gait
    from .gait.problem import ShootingProblem as ShootingProblem
    from .gait.shooting import residual as residual
    from .gait.shooting import shooting_residual as shooting_residual
    from .gait.symmetry import condition_labels as condition_labels
    from .hybrid.phases import Integrator as Integrator
    from .hybrid.phases import precise as precise
    from .hybrid.results import RESULT_NAMES as RESULT_NAMES
    from .hybrid.results import RESULTS as RESULTS
    from .hybrid.results import result_name as result_name
    from .infra.cache import enable_compilation_cache as enable_compilation_cache
    from .judge.descriptors import gait_descriptors as gait_descriptors
    from .judge.gibbon import CRITERIA as GIBBON_CRITERIA
    from .judge.gibbon import Criterion as Criterion
    from .judge.gibbon import gibbon_likeness as gibbon_likeness
    from .judge.gibbon import judge_stride as judge_stride
    from .judge.report import report as report
    from .judge.report import solution_report as solution_report
    from .judge.verify import verify_gait as verify_gait
    from .model.builders import MODELS as MODELS
    from .model.builders import arm_link as arm_link
    from .model.builders import custom_chain as custom_chain
    from .model.builders import five_link as five_link
    from .model.builders import forearm_link as forearm_link
    from .model.builders import get_model as get_model
    from .model.builders import point_mass_model as point_mass_model
    from .model.builders import rigid_body as rigid_body
    from .model.builders import three_link as three_link
    from .model.builders import torso_link as torso_link
    from .model.builders import two_link as two_link
    from .model.builders import upper_arm_link as upper_arm_link
    from .model.chain import Chain as Chain
    from .model.parameters import Structure as Structure
    from .model.segments import SEGMENTS as SEGMENTS
    from .model.segments import Link as Link
    from .model.segments import cylinder as cylinder
    from .model.segments import glue as glue
    from .model.segments import massless as massless
    from .model.segments import point_mass as point_mass
    from .model.segments import segment as segment
    from .searcher.batch import CODES as SEARCH_CODES
    from .searcher.batch import BatchResult as BatchResult
    from .searcher.batch import SearchSettings as SearchSettings
    from .searcher.batch import batch_newton as batch_newton
    from .searcher.dedup import deduplicate as deduplicate
    from .searcher.guesses import box_sample as box_sample
    from .searcher.guesses import energy_phase_grid as energy_phase_grid
    from .searcher.guesses import mid_swing_kinetic_energy as mid_swing_kinetic_energy
    from .searcher.run import SearchResult as SearchResult
    from .searcher.run import search as search
    from .solver.newton import Newton as Newton
    from .solver.newton import NewtonResult as NewtonResult
    from .solver.newton import newton_solve as newton_solve
    from .solver.solve import Solution as Solution
    from .solver.solve import jacobian as jacobian
    from .solver.solve import solve as solve
    from .solver.solve import solve_problem as solve_problem
    from .stability.along import floquet_along as floquet_along
    from .stability.family import family_dimension as family_dimension
    from .stability.floquet import Floquet as Floquet
    from .stability.floquet import floquet as floquet
    from .stability.sensitivity import Sensitivity as Sensitivity
    from .stability.sensitivity import sensitivity as sensitivity
    from .stride.catch_speed import catch_speed_fit as catch_speed_fit
    from .stride.reconstruct import StrideRecord as StrideRecord
    from .stride.reconstruct import simulate_strides as simulate_strides
    from .viz import plot as plot
    from .viz.animation import animate as animate
    from .viz.animation import frame_times as frame_times
    from .viz.branch import plot_atlas as plot_atlas
    from .viz.branch import plot_branch as plot_branch
    from .viz.figures import energy_parts as energy_parts
    from .viz.figures import hand_distance as hand_distance
    from .viz.figures import plot_hand_distance as plot_hand_distance
    from .viz.figures import plot_search_map as plot_search_map
    from .viz.figures import plot_snapshots as plot_snapshots
    from .viz.figures import plot_summary as plot_summary
    from .viz.figures import snapshot_times as snapshot_times
    from .viz.floquet import plot_floquet as plot_floquet
    from .viz.gallery import plot_gallery as plot_gallery
    from .viz.poses import Segment as Segment
    from .viz.poses import pose_at as pose_at
    from .viz.poses import segments as segments
    from .viz.study import plot_study as plot_study

# The same names, literally, for type checkers (`sorted(_EXPORTS)`, tested).
__all__ = [
    "BatchResult",
    "Branch",
    "Chain",
    "Continuation",
    "Criterion",
    "Family",
    "Floquet",
    "GIBBON_CRITERIA",
    "Gait",
    "Homotopy",
    "Integrator",
    "Link",
    "MODELS",
    "Newton",
    "NewtonResult",
    "ParameterStudy",
    "RESULTS",
    "RESULT_NAMES",
    "SEARCH_CODES",
    "SEGMENTS",
    "SearchResult",
    "SearchSettings",
    "Segment",
    "Sensitivity",
    "ShootingProblem",
    "Solution",
    "StrideRecord",
    "Structure",
    "WholeStride",
    "animate",
    "arm_link",
    "batch_newton",
    "box_sample",
    "catch_speed_fit",
    "condition_labels",
    "continue_gait",
    "custom_chain",
    "cylinder",
    "deduplicate",
    "enable_compilation_cache",
    "energy_parts",
    "energy_phase_grid",
    "family_dimension",
    "five_link",
    "floquet",
    "floquet_along",
    "forearm_link",
    "frame_times",
    "gait_descriptors",
    "get_model",
    "gibbon_likeness",
    "glue",
    "hand_distance",
    "homotopy",
    "jacobian",
    "judge_stride",
    "load_solution",
    "massless",
    "mid_swing_kinetic_energy",
    "newton_solve",
    "parameter_study",
    "plot",
    "plot_atlas",
    "plot_branch",
    "plot_floquet",
    "plot_gallery",
    "plot_hand_distance",
    "plot_search_map",
    "plot_snapshots",
    "plot_study",
    "plot_summary",
    "point_mass",
    "point_mass_model",
    "pose_at",
    "precise",
    "report",
    "residual",
    "result_name",
    "rigid_body",
    "save_solution",
    "search",
    "search_asymmetric",
    "segment",
    "segments",
    "sensitivity",
    "shooting_residual",
    "simulate_strides",
    "snapshot_times",
    "solution_report",
    "solve",
    "solve_problem",
    "solve_whole_stride",
    "three_link",
    "torso_link",
    "two_link",
    "upper_arm_link",
    "verify_gait",
]


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'jaxbrach' has no attribute {name!r}") from None
    module, _, attribute = module.partition(":")
    value = getattr(importlib.import_module(f".{module}", __name__), attribute or name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
