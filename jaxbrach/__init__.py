"""jaxbrach: collisionless periodic brachiation gaits by differentiable shooting in JAX.

Importing jaxbrach switches JAX to float64 (`jax_enable_x64`; without importing jax: through
the JAX_ENABLE_X64 environment variable when jax is not imported yet).  The public names
below (`_EXPORTS`) are loaded lazily, when first used, so that `jaxbrach --help` is quick
and the command line can configure equinox before it is imported; `import jaxbrach` loads
neither matplotlib nor scipy.  The same names are imported under `TYPE_CHECKING` for IDEs
and type checkers (tests/test_public_api.py keeps the lists equal).

Importing jaxbrach changes nothing else in the process: no other setting of JAX or of any
other library, no other environment variable.  In particular equinox's runtime checks
(`eqx.error_if`, behind every optimistix, lineax and diffrax solve) are NaN checks in the
programs jaxbrach traces, and only there (`jaxbrach._compat.error_mode`): jaxbrach reports
every failure as a result code, and with equinox's default ("raise") every check is a host
callback (batched searches run ~3x slower, and compiled programs cannot go into JAX's
persistent compilation cache).  A user's own checks keep the user's mode (EQX_ON_ERROR,
default "raise"), whichever is imported first and whatever jaxbrach has run; where the
environment variable EQX_ON_ERROR is set, that choice stands for jaxbrach's programs too.
"""

import importlib
import os as _os
import sys as _sys
from typing import TYPE_CHECKING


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
    "ShootingFn": "solver.newton",
    "ShootingNewton": "solver.newton",
    "ShootingProblem": "gait.problem",
    "solve_problem": "solver.solve",
    "RESULTS": "hybrid.results",
    "Solution": "solver.solve",
    "jacobian": "solver.solve",
    "result_name": "hybrid.results",
    "solve": "solver.solve",
    "StrideRecord": "stride.reconstruct",
    "simulate_strides": "stride.reconstruct",
    "NotAGait": "stride.simulation",
    "simulate": "stability.simulate",
    "simulate_grid": "stability.simulate",
    "verify_gait": "judge.verify",
    "WholeStride": "asymmetric.shooting",
    "solve_whole_stride": "asymmetric.newton",
    "search_asymmetric": "asymmetric.search",
    "parameter_study": "continuation.study",
    "ParameterStudy": "continuation.study_result",
    "solution_report": "judge.report",
    "gait_descriptors": "judge.descriptors",
    "gibbon_likeness": "judge.gibbon",
    "judge_stride": "judge.gibbon",
    "GIBBON_CRITERIA": "judge.gibbon:CRITERIA",
    "Criterion": "judge.gibbon",
    "report": "judge.report",
    "plot": "viz",
    "RESULT_NAMES": "hybrid.results",
    "load_solution": "files.solution",
    "family_dimension": "stability.family",
    "floquet": "stability.floquet",
    "Floquet": "stability.floquet",
    "floquet_along": "stability.along",
    "catch_speed_fit": "stride.catch_speed",
    "sensitivity": "stability.sensitivity",
    "Sensitivity": "stability.sensitivity",
    "Continuation": "continuation.points",
    "Branch": "continuation.points",
    "Family": "continuation.family",
    "continue_gait": "continuation.run",
    "Homotopy": "continuation.homotopy",
    "homotopy": "continuation.homotopy",
    "save_solution": "judge.report",
    "BatchResult": "searcher.batch",
    "SEARCH_CODES": "searcher.batch:CODES",
    "SearchSettings": "searcher.settings",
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
    "hand_to_hold": "viz.figures",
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
    from .judge.report import save_solution as save_solution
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
    from .searcher.batch import batch_newton as batch_newton
    from .searcher.dedup import deduplicate as deduplicate
    from .searcher.guesses import box_sample as box_sample
    from .searcher.guesses import energy_phase_grid as energy_phase_grid
    from .searcher.guesses import mid_swing_kinetic_energy as mid_swing_kinetic_energy
    from .searcher.run import SearchResult as SearchResult
    from .searcher.run import search as search
    from .searcher.settings import SearchSettings as SearchSettings
    from .solver.newton import Newton as Newton
    from .solver.newton import NewtonResult as NewtonResult
    from .solver.newton import ShootingFn as ShootingFn
    from .solver.newton import ShootingNewton as ShootingNewton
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
    from .stability.simulate import simulate as simulate
    from .stability.simulate import simulate_grid as simulate_grid
    from .stride.catch_speed import catch_speed_fit as catch_speed_fit
    from .stride.reconstruct import StrideRecord as StrideRecord
    from .stride.reconstruct import simulate_strides as simulate_strides
    from .stride.simulation import NotAGait as NotAGait
    from .viz import plot as plot
    from .viz.animation import animate as animate
    from .viz.animation import frame_times as frame_times
    from .viz.figures import energy_parts as energy_parts
    from .viz.figures import hand_to_hold as hand_to_hold
    from .viz.figures import snapshot_times as snapshot_times
    from .viz.poses import Segment as Segment
    from .viz.poses import pose_at as pose_at
    from .viz.poses import segments as segments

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
    "NotAGait",
    "ParameterStudy",
    "RESULTS",
    "RESULT_NAMES",
    "SEARCH_CODES",
    "SEGMENTS",
    "SearchResult",
    "SearchSettings",
    "Segment",
    "Sensitivity",
    "ShootingFn",
    "ShootingNewton",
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
    "hand_to_hold",
    "homotopy",
    "jacobian",
    "judge_stride",
    "load_solution",
    "massless",
    "mid_swing_kinetic_energy",
    "newton_solve",
    "parameter_study",
    "plot",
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
    "simulate",
    "simulate_grid",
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


# Names of an earlier release, kept one more as aliases that warn (`__getattr__`): name ->
# ("module" or "module:attribute", what to use instead).  jaxbrach.plot is the one
# plotting API: each of its functions takes a result and returns a matplotlib Figure.
_DEPRECATED = {
    "plot_snapshots": ("viz.figures", "jaxbrach.plot.snapshots(solution)"),
    "plot_hand_distance": ("viz.figures", "jaxbrach.plot.hand_distance(solution)"),
    "plot_search_map": ("viz.figures", "jaxbrach.plot.search_map(result)"),
    "plot_summary": ("viz.figures", "jaxbrach.plot.summary(entries)"),
    "plot_branch": ("viz.branch", "jaxbrach.plot.branch(family)"),
    "plot_atlas": ("viz.branch", "jaxbrach.plot.atlas(families)"),
    "plot_floquet": ("viz.floquet", "jaxbrach.plot.floquet(doc)"),
    "plot_gallery": ("viz.gallery", "jaxbrach.plot.gallery(entries)"),
    "plot_study": ("viz.study", "jaxbrach.plot.study(study)"),
    "hand_distance": ("viz.figures:hand_to_hold", "jaxbrach.hand_to_hold(model, record)"),
}


def __getattr__(name):
    if name in _DEPRECATED:
        import warnings

        module, instead = _DEPRECATED[name]
        warnings.warn(
            f"jaxbrach.{name} is deprecated and goes in the next release: use {instead}, "
            "which returns a matplotlib Figure (fig.savefig(path) writes it)"
            if name.startswith("plot_")
            else f"jaxbrach.{name} is deprecated and goes in the next release: use {instead}",
            DeprecationWarning,
            stacklevel=2,
        )
        module, _, attribute = module.partition(":")
        return getattr(importlib.import_module(f".{module}", __name__), attribute or name)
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
