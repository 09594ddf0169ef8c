import functools
import os
from pathlib import Path

import jax
import pytest

import jaxbrach  # noqa: F401  (switches on float64)

# As diffrax's own tests: no implicit rank promotion, no implicit dtype promotion (an int
# array meeting a float one, float32 meeting float64, must be converted on purpose).
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")

# One compilation cache for the whole test session, never the user's (~/.cache/jaxbrach):
# the controller makes a temporary folder before any worker starts and every worker, and
# every subprocess a test starts, inherits it through JAXBRACH_CACHE_DIR (CI sets its own,
# which stands).  The fixtures that switch the persistent cache on honour the variable.
_SESSION_CACHE = "JAXBRACH_TEST_SESSION_CACHE"  # set when the folder is this session's own
if "JAXBRACH_CACHE_DIR" not in os.environ and not os.environ.get("PYTEST_XDIST_WORKER"):
    import tempfile

    os.environ["JAXBRACH_CACHE_DIR"] = tempfile.mkdtemp(prefix="jaxbrach-test-cache-")
    os.environ[_SESSION_CACHE] = os.environ["JAXBRACH_CACHE_DIR"]

# ... and switched on in every worker from the start, as the command line and the notebooks
# switch it on: a program any worker, notebook kernel or command compiles is compiled once for
# the session (before, seven files switched it on as they ran, and the files before them in
# the same worker compiled for themselves alone).
jaxbrach.enable_compilation_cache()

# The order in which the two workers take the files (pyproject: `--dist loadfile
# --no-loadscope-reorder`): the longest first, so that the files left for the end are short
# and both workers finish together.  xdist's own order (the most tests first) left the two
# longest notebooks to the end: one worker ran alone for 87-195 s.  Seconds measured on the
# 2-core machine at CI sizes (25 December, one worker's share of each file); a file not
# listed comes after these, in collection order.  Only the finishing time depends on it.
LONGEST_FIRST = (
    "tests/test_continuation.py",  # 339 s
    "tests/test_shooting.py",  # 324 s
    "notebooks/05_homotopy.ipynb",  # 274 s
    "tests/test_search.py",  # 235 s
    "tests/test_distributed.py",  # 215 s
    "notebooks/06_stability.ipynb",  # 194 s
    "tests/test_python_api.py",  # 171 s
    "tests/test_model_params.py",  # 104 s
    "tests/test_five_link_continuous.py",  # 102 s
    "tests/test_warm_start.py",  # 96 s
    "tests/test_problem.py",  # 86 s
    "tests/test_dynamics.py",  # 82 s
    "tests/test_whole_stride.py",  # 74 s
    "tests/test_interrupt.py",  # 74 s
    "tests/test_root_finder.py",  # 60 s
    "tests/test_plastic.py",  # 56 s
    "notebooks/04_build_your_own.ipynb",  # 53 s
    "tests/test_stride_map.py",  # 51 s
    "notebooks/01_tour.ipynb",  # 51 s
    "tests/test_sensitivity.py",  # 39 s
)


def pytest_collection_modifyitems(config, items):
    """The files in `LONGEST_FIRST`'s order, each file's tests in their own order."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


MODEL_NAMES = ("point-mass", "rigid-body", "two-link", "three-link", "five-link")


@pytest.fixture(scope="session")
def reproduced():
    """Every published gait solved once (shared by the tests that check them)."""
    from jaxbrach.reproduce.published import PUBLISHED
    from jaxbrach.reproduce.run import preload_reports, reproduce_one

    preload_reports(PUBLISHED)  # as `jaxbrach reproduce` does
    out = {}
    for pub in PUBLISHED:
        row, (model, gait, report) = reproduce_one(pub)
        out[(pub.model, pub.gait)] = (pub, row, model, gait, report)
    return out


def pytest_unconfigure(config):
    """The session's own cache folder goes with the session (the controller's, once every
    worker has finished)."""
    folder = os.environ.get(_SESSION_CACHE)
    if folder and not os.environ.get("PYTEST_XDIST_WORKER"):
        import shutil

        shutil.rmtree(folder, ignore_errors=True)


def pytest_configure(config):
    """With JAXBRACH_EXECUTED_NOTEBOOKS=DIR (`.ci/run` sets it), every notebook that nbmake
    runs without error is also written, outputs included, to DIR/notebooks/ (the
    repository's layout: the docs build reads DIR as a source folder); the docs build that
    follows renders those instead of executing each notebook a second time
    (docs/hooks/notebooks.py; about 4.5 of CI's minutes on two cores)."""
    folder = os.environ.get("JAXBRACH_EXECUTED_NOTEBOOKS")
    if folder:
        _keep_executed_notebooks(Path(folder))


def _keep_executed_notebooks(folder: Path) -> None:
    """Wrap nbmake's `NotebookRun.execute` (never replaced: it runs as it is, and its result
    is returned unchanged) to write each notebook it ran without error under `folder`."""
    try:
        from nbmake import nb_run
    except ImportError:  # no nbmake: no notebooks are run, nothing to keep
        return
    import nbformat

    run = nb_run.NotebookRun.execute
    if getattr(run, "_keeps_to", None) is not None:
        return

    @functools.wraps(run)
    def execute(self):
        res = run(self)
        if res.error is None:
            (folder / "notebooks").mkdir(parents=True, exist_ok=True)
            name = Path(self.filename).name
            tmp = folder / "notebooks" / f".{name}.{os.getpid()}"
            nbformat.write(res.nb, str(tmp))
            tmp.replace(folder / "notebooks" / name)  # never a half-written notebook
        return res

    execute._keeps_to = folder
    nb_run.NotebookRun.execute = execute
