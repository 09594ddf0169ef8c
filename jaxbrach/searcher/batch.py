"""Batched search: Newton from many guesses at once, deduplicated and classified.

Each guess runs the Newton core (`solver/newton.py`, its own loop: converged, diverged or
failed members stop at once) so that one bad member never stalls or spoils the batch. Under
`lax.map` every member stops at its own time (best on CPU); under `vmap` the batch runs to
its slowest member but uses wide SIMD/GPU lanes. The batch is processed in fixed-size chunks
(memory stays flat as N grows, one compiled program serves every chunk); with several
devices a chunk is sharded over all of them (`shard_map`), and on CPU several chunks run at
once, one per worker thread (see `batch_newton`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
import warnings
from collections.abc import Callable

import equinox as eqx
import jax
import numpy as np

from .._compat.structure_checks import sharding_blind_structure_checks
from ..gait.gaits import Gait
from ..gait.problem import ShootingProblem, unknowns_from_mask
from ..hybrid.phases import Integrator
from ..infra.exported import exported_program
from ..infra.jit import jit
from ..infra.pool import run_pool
from ..model.chain import Chain
from ..solver.newton import Newton, newton_solve
from ..solver.results import RESULT_NAMES, code
from .dedup import Deduplicator
from .layout import (
    device_interleave,
    empty_outputs,
    padded_chunk,
    search_devices,
    search_params,
)
from .settings import SearchSettings

# Per-guess result codes: integer values of RESULTS (the same vocabulary as `solve`).
CODES = RESULT_NAMES
"""A search's per-guess result codes by value: `CODES[code]` is its name (the same tuple as
`jaxbrach.RESULT_NAMES`; public as `jaxbrach.SEARCH_CODES`)."""
CONVERGED, NEWTON_FAILED, OUT_OF_RANGE = (
    code("successful"),
    code("newton_failed"),
    code("out_of_range"),
)
NO_RELEASE, NO_SECTION, NONFINITE = code("no_release"), code("no_section"), code("not_finite")
SINGULAR = code("singular")
_REPORTED = (
    "successful",
    "newton_failed",
    "out_of_range",
    "no_release",
    "no_section",
    "not_finite",
)
DEDUP_BATCH_TOL = 1e-5  # batch roots (residual <= 1e-6) of one gait agree to this


def masked_newton(
    model: Chain, gait: Gait, p0, free_idx, newton: Newton, integ: Integrator, loose=None
):
    """The Newton core (`solver.newton.newton_solve`) on one guess: it stops as soon as it
    converges, leaves the box, hits a non-finite value or a phase never reaches its event.

    Returns (params, max |residual|, steps, code (a RESULTS value), (t_release, t_section,
    y_section) of the half stride at the returned params).
    """
    free = np.zeros(gait.n_params(model), bool)
    free[np.asarray(free_idx)] = True
    problem = ShootingProblem(model, gait, unknowns_from_mask(model, gait, free))
    out = newton_solve(problem, p0[free_idx], p0, newton, integ, loose)
    half = (out.half.t_release, out.half.t_section, out.half.y_section)
    return out.point, out.residual_max, out.steps, out.result._value, half


@dataclasses.dataclass
class BatchResult:
    """Per-guess results of a batched Newton (NumPy arrays, row i for guess i).

    Attributes:
        params: (N, P) the point at the end (rates..., theta_rel in rad).
        residual: (N,) max |residual| there (NaN where an event was not reached).
        steps: (N,) Newton steps taken.
        code: (N,) result codes (`RESULT_NAMES[code]` names them).
        t_release: (N,) release times (s) of the half stride at `params`.
        t_section: (N,) section times (s).
        y_section: (N, state size) section states (meaningful where converged).
        devices: the number of devices it ran on.
        strategy: "vmap" or "map" (how each device ran its rows).
        compile_s: trace + lower + XLA compile before the first chunk (s, all devices).
        elapsed_s: wall time (s).
        workers: calls in flight at once (each `chunk` rows per device).
    """

    params: np.ndarray
    residual: np.ndarray
    steps: np.ndarray
    code: np.ndarray
    t_release: np.ndarray
    t_section: np.ndarray
    y_section: np.ndarray
    devices: int
    strategy: str
    compile_s: float  # trace + lower + XLA compile, before the first chunk (all devices)
    elapsed_s: float
    workers: int = 1  # calls at once (each `chunk` rows per device)

    @property
    def converged(self) -> np.ndarray:
        return self.code == CONVERGED

    def counts(self) -> dict[str, int]:
        """Guesses per result name: the usual ones always, any other that occurred."""
        out = {name: int(np.sum(self.code == code(name))) for name in _REPORTED}
        for c in np.unique(self.code):
            out.setdefault(CODES[int(c)], int(np.sum(self.code == c)))
        return out


@jit
def _batch_chunk(
    model: Chain,
    gait: Gait,
    free: tuple[bool, ...],
    newton: Newton,
    integ: Integrator,
    loose,
    strategy: str,
    batch_size: int | None,
    ps,
):
    """One chunk (chunk, P) -> per-member results (p, r, steps, code, half stride).
    Module-level and filter-jitted, so every chunk and every later call with the same
    structure reuses it; tolerances come in as arrays (`_traced_tolerances`), so the
    polish at tight tolerances reuses the batch's program too."""
    free_idx = np.flatnonzero(np.asarray(free))

    def one(p0):
        return masked_newton(model, gait, p0, free_idx, newton, integ, loose)

    if strategy == "vmap":
        return jax.vmap(one)(ps)
    return jax.lax.map(one, ps, batch_size=batch_size)


_AXIS = "guesses"  # the mesh axis a batch is sharded over


@jit
def _sharded_batch_chunk(mesh: jax.sharding.Mesh, *args):
    """`_batch_chunk` over every device of `mesh` at once (`shard_map`): each device runs
    the one-device program on its own rows of the last argument, (devices * chunk, P), so
    a member's result does not depend on the device count.  One program, compiled once
    for all devices; no collective.  Trace and lower it inside
    `sharding_blind_structure_checks()` (`_compat/structure_checks.py`)."""
    P = jax.sharding.PartitionSpec
    dynamic, static = eqx.partition(args[:-1], eqx.is_array)

    def body(dynamic, ps):
        return _batch_chunk.__wrapped__(*eqx.combine(dynamic, static), ps)

    # check_vma=False: diffrax's and optimistix's loops carry values that shard_map's
    # replication check cannot follow; every row is independent, so there is nothing to check.
    return jax.shard_map(
        body, mesh=mesh, in_specs=(P(), P(_AXIS)), out_specs=P(_AXIS), check_vma=False
    )(dynamic, args[-1])


def _traced_tolerances(newton: Newton, integ: Integrator):
    """Tolerances, bounds and end times as 0-d arrays: traced, not baked into the program."""

    def traced(module, *names):
        return dataclasses.replace(
            module, **{k: np.asarray(getattr(module, k), np.float64) for k in names}
        )

    return (
        traced(newton, "rtol", "atol", "residual_tol", "rate_bound"),
        traced(integ, "rtol", "atol", "t_max", "event_tol"),
    )


def _static_args(anon: Chain, gait: Gait, free: tuple, settings: SearchSettings, strategy: str):
    """The chunk program's arguments before the guesses (tolerances as traced arrays)."""
    static = (anon, gait, free, *_traced_tolerances(settings.newton, settings.integrator))
    static += (np.asarray(settings.loose_tol, np.float64),)
    static += (strategy, settings.resolved_batch_size(gait))
    return static


def _mesh_and_placement(devices: list):
    """(mesh, placement): no mesh and the device itself for one device, else a one-axis mesh."""
    if len(devices) == 1:
        mesh, placement = None, devices[0]
    else:
        mesh = jax.sharding.Mesh(np.array(devices), (_AXIS,))
        placement = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(_AXIS))
    return mesh, placement


def _prepare_program(program: list, static, mesh, placement, size, n_p, devices, on_traced):
    """Trace (or load from the on-disk store), lower and compile the chunk program
    before any chunk runs, so that `on_traced` can start other tracing while XLA
    compiles (GIL released)."""
    x0 = jax.device_put(np.zeros((size, n_p)), placement)
    fn, args = (
        (_batch_chunk, (*static, x0))
        if mesh is None
        else (_sharded_batch_chunk, (mesh, *static, x0))
    )

    def checks():  # what tracing the sharded program needs (`_compat/structure_checks.py`)
        return contextlib.nullcontext() if mesh is None else sharding_blind_structure_checks()

    lowered = None
    if devices[0].platform == jax.default_backend():
        with checks():
            stored = exported_program("search-chunk", fn.__wrapped__, args)
        if stored is not None:
            try:
                lowered = stored.lower(*args)
            except Exception as err:  # noqa: BLE001  (a stored program that does not fit)
                warnings.warn(
                    f"jaxbrach: the stored search program does not fit these arguments "
                    f"({type(err).__name__}: {err}); tracing it instead",
                    RuntimeWarning,
                    stacklevel=2,
                )
                lowered = None
    if lowered is None:
        try:
            with checks():
                lowered = fn.lower(*args)
        except Exception as err:
            if mesh is None:
                raise
            raise RuntimeError(
                f"could not shard the search over {len(devices)} devices ({err}). "
                "Search on one device instead: devices=[jax.devices()[0]] (command "
                "line: without --xla_force_host_platform_device_count, or with "
                "CUDA_VISIBLE_DEVICES=0), and please report it with your equinox and "
                "lineax versions (jaxbrach._compat.structure_checks)."
            ) from err
    if on_traced is not None:
        on_traced()
    program[0] = lowered.compile()


def _run_chunks(
    run_chunk,
    prepare,
    starts,
    outs: tuple,
    model: Chain,
    N: int,
    settings,
    devices,
    progress,
    done=None,
    on_chunk=None,
):
    """Run every chunk not in `done` (index -> results) on the worker pool into `outs`,
    calling `on_chunk(i, results)` as each finishes; return (compile_s, elapsed_s, workers).
    An interrupt stops the pool (the running chunks finish and are dropped)."""
    t0 = time.perf_counter()
    n_done, n_conv = 0, 0
    distinct = Deduplicator(DEDUP_BATCH_TOL)
    workers = settings.resolved_workers(devices)
    ready: list[float] = []
    done = done or {}

    def put(i, results):
        nonlocal n_done, n_conv
        c, sl = results[3], slice(starts[i], starts[i] + len(results[3]))
        for out, x in zip(outs, results, strict=True):
            out[sl] = x
        n_done, n_conv = n_done + len(c), n_conv + int(np.sum(c == CONVERGED))
        distinct.add(results[0][c == CONVERGED, : model.n])

    for i in sorted(done):
        put(i, done[i])
    todo = [i for i in range(len(starts)) if i not in done]
    tasks = run_pool(
        lambda j: run_chunk(todo[j]),
        len(todo),
        workers,
        prepare,
        lambda: ready.append(time.perf_counter()),
    )
    with contextlib.closing(tasks):  # an error here (in `progress`, say) stops the workers
        for j, results in tasks:
            put(todo[j], results)
            if on_chunk is not None:
                on_chunk(todo[j], results)
            if progress:
                progress(n_done, N, n_conv, len(distinct))
    return max(ready, default=t0) - t0, time.perf_counter() - t0, workers


def batch_newton(
    model: Chain,
    gait: Gait,
    guesses,
    *,
    release_deg: float | None = None,
    free: tuple[bool, ...] | None = None,
    settings: SearchSettings = SearchSettings(),
    devices=None,
    progress: Callable[..., None] | None = None,
    on_traced: Callable[[], None] | None = None,
    done: dict | None = None,
    on_chunk: Callable[[int, tuple], None] | None = None,
) -> BatchResult:
    """Masked Newton from every row of `guesses` (N, n rates), sharded over `devices`.

    The guesses are cut into fixed-size calls of `settings.chunk` rows per device (one
    compiled program, static shapes, flat memory).  With several devices one program runs
    on all of them at once (`shard_map` over a one-axis mesh, compiled once): each device
    runs the one-device program on its own rows, with no collective.  `settings.workers`
    threads each take the next unstarted call, so on CPU several calls run at once (XLA
    releases the GIL while a program runs).  Every guess is independent, so the results do
    not depend on the worker count (bit-identical) nor on the device count beyond
    round-off: XLA optimises a partitioned program a little differently, and round-off can
    move a Newton path within its tolerance.  Measured with 1 and 2 devices: identical
    codes, batch roots equal to between 0 (two-link, "map") and 1.3e-6 ("vmap"), polished
    gaits to 1.2e-14.  With the compilation cache on, the traced program (sharded or not)
    is kept on disk too (`infra/exported.py`): a later process loads it instead of tracing it,
    with bit-identical results.

    (optimistix root finds -- diffrax's event location, its implicit JVP -- need
    `_compat.structure_checks.sharding_blind_structure_checks` to trace inside `shard_map`
    with equinox 0.13.8 and lineax 0.1.1; equinox PR #1261.)

    Arguments:
        model: the chain (or its name).
        gait: the gait (or its name).
        guesses: (N, n) initial rates; rows may be anything (NaN, huge): each gets a code.
        release_deg: ricochet release angle, held fixed.
        settings: the Newton, integrator and layout settings (`SearchSettings`).
        free: which of (rates..., release) are unknowns (default: all rates; release fixed).
        devices: distinct JAX devices of one platform (default: all of this process's).
        on_traced: called once, when the program is traced (while XLA compiles it): a
            moment to start other tracing without contending for the GIL.
        progress: called as progress(done, total, n_converged, n_distinct) as chunks
            finish (distinct: converged rates grouped at a relative 1e-5, mirror images
            merged, before any polish).
        done: chunk index -> its results (a resumed search): those chunks are not run.
        on_chunk: called as on_chunk(index, results) as each chunk finishes (chunk i holds
            rows i * chunk * devices onwards; results: the `BatchResult` fields of its rows).

    Returns:
        A `BatchResult`, row i for guess i.
    """
    from ..gait.inputs import as_gait, as_model

    model, gait = as_model(model), as_gait(gait)
    params, n_p, free = search_params(model, gait, guesses, release_deg, free)
    devices = search_devices(devices)
    strategy = settings.resolved_strategy(devices[0].platform)
    anon, free = model.anonymous().with_known_compliance(), tuple(free)  # one elbow form
    n_dev = len(devices)
    size, N = settings.chunk * n_dev, len(params)  # `chunk` rows per device per call
    starts = list(range(0, N, size))
    static = _static_args(anon, gait, free, settings, strategy)
    mesh, placement = _mesh_and_placement(devices)
    lead = () if mesh is None else (mesh,)  # the sharded program's first argument
    program: list = [None]  # the compiled chunk program (all devices)
    perm, unperm = device_interleave(n_dev, settings.chunk)

    def run_chunk(i):
        chunk, real = padded_chunk(params, starts[i], size)  # NaN rows: not finite, dropped
        x = jax.device_put(chunk[perm], placement)
        p, r, k, c, (tr, ts, y) = jax.block_until_ready(program[0](*lead, *static, x))
        out = (p, r, k, c, tr, ts, y)
        return [np.asarray(x)[unperm][:real] for x in out]

    # A partial, not a closure: the pool calls `_prepare_program` itself, so its warning
    # (stacklevel=2) still names the pool's call.
    prepare = functools.partial(
        _prepare_program, program, static, mesh, placement, size, n_p, devices, on_traced
    )

    outs = empty_outputs(N, n_p, model, gait)
    compile_s, elapsed_s, workers = _run_chunks(
        run_chunk, prepare, starts, outs, model, N, settings, devices, progress, done, on_chunk
    )
    return BatchResult(*outs, len(devices), strategy, compile_s, elapsed_s, workers)
