"""Batched search: Newton from many guesses at once, deduplicated and classified.

Each guess runs a *masked* Newton (its own loop: converged, diverged or failed members stop
at once) so that one bad member never stalls or spoils the batch.  Under `lax.map` every
member stops at its own time (best on CPU); under `vmap` the batch runs to its slowest
member but uses wide SIMD/GPU lanes.  The batch is sharded over every JAX device with
`jax.shard_map`, and processed in fixed-size chunks, so memory stays flat as N grows and
the compiled program is reused for every chunk.
"""

from __future__ import annotations

import dataclasses
import math
import queue
import sys
import threading
import time
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np

from ._model import Chain
from ._phases import Integrator
from ._shooting import STATUS_NO_RELEASE, STATUS_NO_SECTION, Gait, residual
from ._solve import RESULTS, Newton, check_unknowns

# Per-guess result codes (names are the RESULTS items whose messages explain them).
CODES = ("successful", "newton_failed", "out_of_range", "no_release", "no_section", "nonfinite")
CONVERGED, NEWTON_FAILED, OUT_OF_RANGE, NO_RELEASE, NO_SECTION, NONFINITE = range(6)
_RUNNING = -1


def code_message(code: int) -> str:
    return RESULTS[getattr(RESULTS, CODES[code])]


class SearchSettings(eqx.Module):
    """Settings of a batched search.

    Arguments:
        newton: tolerances, step cap (default 25) and the box on |rates| (default 60 1/s).
            The batch accepts a root at max |residual| <= 1e-7; every distinct root is then
            polished by `solve` at full accuracy.
        integrator: per-phase integration: Tsit5 at 1e-9 (3x cheaper than the 1e-13 of a
            single solve) and a short t_max so guesses that never reach their event stop.
        strategy: "map" (each member stops on its own; CPU default), "vmap" (whole chunk in
            lock-step; GPU default) or "auto".
        batch_size: members vmapped together inside `lax.map` (strategy "map").
        chunk: guesses per device per compiled call.
    """

    newton: Newton = Newton(max_steps=25, rate_bound=60.0, residual_tol=1e-7)
    integrator: Integrator = Integrator(
        solver=diffrax.Tsit5(), rtol=1e-9, atol=1e-9, t_max=2.5, max_steps=2048
    )
    strategy: str = eqx.field(static=True, default="auto")
    batch_size: int = eqx.field(static=True, default=1)
    chunk: int = eqx.field(static=True, default=256)

    def resolved_strategy(self) -> str:
        if self.strategy == "auto":
            return "map" if jax.default_backend() == "cpu" else "vmap"
        if self.strategy not in ("map", "vmap"):
            raise ValueError(f"strategy must be 'auto', 'map' or 'vmap', got {self.strategy!r}")
        return self.strategy


def masked_newton(model: Chain, gait: Gait, p0, free_idx, newton: Newton, integ: Integrator):
    """Newton on one guess, stopping as soon as it converges, leaves the box, hits a
    non-finite value or a phase never reaches its event.

    Returns (params, max |residual|, steps, code).
    """

    def F(z):
        res, hs = residual(model, gait, p0.at[free_idx].set(z), integ)
        return res, (res, hs.status)

    def cond(state):
        z, k, code, rmax = state
        return code == _RUNNING

    def body(state):
        z, k, code, _ = state
        J, (r, status) = jax.jacfwd(F, has_aux=True)(z)
        rmax = jnp.max(jnp.abs(r))
        finite = jnp.all(jnp.isfinite(z)) & jnp.all(jnp.isfinite(r)) & jnp.all(jnp.isfinite(J))
        rates = p0.at[free_idx].set(z)[: model.n]
        code = jnp.where(rmax <= newton.residual_tol, CONVERGED, _RUNNING)
        code = jnp.where(
            k >= newton.max_steps, jnp.where(code == CONVERGED, code, NEWTON_FAILED), code
        )
        code = jnp.where(status == STATUS_NO_SECTION, NO_SECTION, code)
        code = jnp.where(status == STATUS_NO_RELEASE, NO_RELEASE, code)
        code = jnp.where(jnp.any(jnp.abs(rates) > newton.rate_bound), OUT_OF_RANGE, code)
        code = jnp.where(finite, code, NONFINITE)
        Jsafe = jnp.where(finite, J, jnp.eye(J.shape[0]))
        step = lx.linear_solve(
            lx.MatrixLinearOperator(Jsafe), jnp.where(finite, r, 0.0), lx.LU(), throw=False
        ).value
        z = jnp.where((code == _RUNNING) & jnp.all(jnp.isfinite(step)), z - step, z)
        code = jnp.where((code == _RUNNING) & ~jnp.all(jnp.isfinite(step)), NONFINITE, code)
        return z, k + 1, code, jnp.where(finite, rmax, jnp.inf)

    z0 = p0[free_idx]
    bad0 = ~jnp.all(jnp.isfinite(p0))
    init = (
        jnp.where(bad0, 0.0, z0),
        jnp.asarray(0),
        jnp.where(bad0, NONFINITE, _RUNNING),
        jnp.asarray(jnp.inf),
    )
    z, k, code, rmax = jax.lax.while_loop(cond, body, init)
    p = jnp.where(bad0, p0, p0.at[free_idx].set(z))
    return p, rmax, k, code


@dataclasses.dataclass
class BatchResult:
    """Per-guess results (NumPy): params (N, P), residual (N,), steps (N,), code (N,)."""

    params: np.ndarray
    residual: np.ndarray
    steps: np.ndarray
    code: np.ndarray
    devices: int
    strategy: str
    compile_s: float
    elapsed_s: float

    @property
    def converged(self) -> np.ndarray:
        return self.code == CONVERGED

    def counts(self) -> dict[str, int]:
        return {CODES[c]: int(np.sum(self.code == c)) for c in range(len(CODES))}


@eqx.filter_jit
def _batch_chunk(model: Chain, gait: Gait, free: tuple[bool, ...], settings: SearchSettings, ps):
    """One chunk (chunk, P) -> per-member results (p, r, steps, code).  Module-level and
    filter-jitted, so every chunk and every later call with the same structure reuses it."""
    free_idx = np.flatnonzero(np.asarray(free))

    def one(p0):
        return masked_newton(model, gait, p0, free_idx, settings.newton, settings.integrator)

    if settings.resolved_strategy() == "vmap":
        return jax.vmap(one)(ps)
    return jax.lax.map(one, ps, batch_size=settings.batch_size)


def batch_newton(
    model: Chain,
    gait: Gait,
    guesses,
    *,
    release_deg: float | None = None,
    free: tuple[bool, ...] | None = None,
    settings: SearchSettings = SearchSettings(),
    devices=None,
    progress: Callable[[int, int, int], None] | None = None,
) -> BatchResult:
    """Masked Newton from every row of `guesses` (N, n rates), spread over `devices`.

    The guesses are cut into fixed-size chunks (one compiled program, static shapes, flat
    memory).  Each device has a worker thread that takes the next unstarted chunk, runs it
    on its device and hands the result back, so D devices work at once (XLA releases the
    GIL while a program runs).  Every guess is independent, so the results do not depend
    on D or on which device ran which chunk.

    (Why not `shard_map`: with equinox <= 0.13.8 any optimistix root find -- diffrax's
    event-time Newton and its implicit JVP -- fails inside `shard_map` ("Closure-converted
    function called with different dynamic arguments"; equinox PR #1261, diffrax issue
    #765).  Per-device chunks need no collective and work on every backend.)

    Arguments:
        guesses: (N, n) initial rates; rows may be anything (NaN, huge): each gets a code.
        release_deg: ricochet release angle, held fixed.
        free: which of (rates..., release) are unknowns (default: all rates; release fixed).
        devices: JAX devices to use (default: all).
        progress: called as progress(done, total, n_converged) as chunks finish.
    """
    guesses = np.asarray(guesses, dtype=float)
    if guesses.ndim != 2 or guesses.shape[1] != model.n:
        raise ValueError(f"guesses must be (N, {model.n}) for {model.name}, got {guesses.shape}")
    n_p = gait.n_params(model)
    if free is None:
        free = (True,) * model.n + ((False,) if gait.ricochet else ())
    check_unknowns(model, gait, free)
    if gait.ricochet:
        if release_deg is None or not 0 < release_deg < 180:
            raise ValueError("ricochet search needs a release angle in (0, 180) degrees")
        extra = np.full((len(guesses), 1), math.radians(release_deg))
        params = np.concatenate([guesses, extra], axis=1)
    else:
        params = guesses
    devices = list(jax.devices()) if devices is None else list(devices)
    strategy = settings.resolved_strategy()
    anon, free = model.anonymous(), tuple(free)
    size, N = settings.chunk, len(params)
    starts = list(range(0, N, size))

    def run_chunk(i, dev):
        start, stop = starts[i], min(starts[i] + size, N)
        chunk = np.empty((size, n_p))
        chunk[: stop - start] = params[start:stop]
        chunk[stop - start :] = params[start]  # pad with a real guess (discarded)
        res = _batch_chunk(anon, gait, free, settings, jax.device_put(chunk, dev))
        return [np.asarray(x)[: stop - start] for x in jax.block_until_ready(res)]

    out_p = np.empty((N, n_p))
    out_r, out_k, out_c = np.empty(N), np.empty(N, int), np.empty(N, int)
    t0 = time.perf_counter()
    compile_s, done, n_conv, first_seen = 0.0, 0, 0, set()
    for i, dev, (p, r, k, c) in _run_on_devices(run_chunk, len(starts), devices):
        sl = slice(starts[i], starts[i] + len(c))
        out_p[sl], out_r[sl], out_k[sl], out_c[sl] = p, r, k, c
        done, n_conv = done + len(c), n_conv + int(np.sum(c == CONVERGED))
        if dev not in first_seen:  # trace + compile + first chunk, on every device
            first_seen.add(dev)
            compile_s = time.perf_counter() - t0
        if progress:
            progress(done, N, n_conv)
    return BatchResult(
        out_p, out_r, out_k, out_c, len(devices), strategy, compile_s, time.perf_counter() - t0
    )


def _run_on_devices(fn, n_tasks: int, devices):
    """Yield (task, device, fn(task, device)) as tasks finish, one worker per device
    taking the next task.  One device: inline, in order.  An exception in any worker
    stops the others after their current task and is raised here."""
    if len(devices) == 1 or n_tasks <= 1:
        for i in range(n_tasks):
            yield i, devices[0], fn(i, devices[0])
        return
    tasks, results = queue.SimpleQueue(), queue.SimpleQueue()
    for i in range(n_tasks):
        tasks.put(i)
    stop = threading.Event()

    def worker(dev):
        while not stop.is_set():
            try:
                i = tasks.get_nowait()
            except queue.Empty:
                return
            try:
                results.put((i, dev, fn(i, dev), None))
            except BaseException as err:  # handed to the caller
                results.put((i, dev, None, err))
                return

    threads = [threading.Thread(target=worker, args=(d,), daemon=True) for d in devices]
    for t in threads:
        t.start()
    try:
        for _ in range(n_tasks):
            while True:
                try:
                    i, dev, res, err = results.get(timeout=0.2)  # stays interruptible
                    break
                except queue.Empty:
                    continue
            if err is not None:
                raise err
            yield i, dev, res
    finally:
        stop.set()
        for t in threads:
            t.join()


# ----------------------------------------------------------------------- guesses
def mid_swing_kinetic_energy(model: Chain, rates) -> np.ndarray:
    """Kinetic energy (J) at the symmetric mid-swing state (all angles 0)."""
    M0 = np.asarray(model.mass_matrix(jnp.zeros(model.n)))
    rates = np.atleast_2d(rates)
    return 0.5 * np.einsum("ni,ij,nj->n", rates, M0, rates)


def energy_phase_grid(model: Chain, n: int, energy=(0.5, 30.0)):
    """The published guess grid for two-rate models: kinetic energy at mid-swing in
    [LO, HI] times phase phi = atan2(rate1, rate2) in [0, pi].

    Returns (rates (N, 2), energies (N,), phases (N,)).
    """
    if model.n != 2:
        raise ValueError(
            f"the energy x phase grid is for two-rate models; {model.name} has {model.n} "
            "rates: use a box (--box LO:HI,...)"
        )
    lo, hi = energy
    if not (0 < lo < hi):
        raise ValueError(f"--energy needs 0 < LO < HI, got {lo},{hi}")
    n_e = max(1, int(round(math.sqrt(n / 2))))
    n_phi = max(1, math.ceil(n / n_e))
    E, phi = np.meshgrid(np.linspace(lo, hi, n_e), np.linspace(0, np.pi, n_phi), indexing="ij")
    E, phi = E.ravel()[:n], phi.ravel()[:n]
    d = np.stack([np.sin(phi), np.cos(phi)], axis=1)
    unit = mid_swing_kinetic_energy(model, d)
    rates = d * np.sqrt(E / unit)[:, None]
    return rates, E, phi


def box_sample(box, n: int, seed: int = 0) -> np.ndarray:
    """A scrambled Halton sample of n points in a box [(lo, hi), ...] of rates."""
    from scipy.stats import qmc

    box = np.asarray(box, dtype=float)
    if box.ndim != 2 or box.shape[1] != 2 or np.any(box[:, 0] >= box[:, 1]):
        raise ValueError("a box is a list of LO:HI pairs with LO < HI, one per rate")
    u = qmc.Halton(d=len(box), scramble=True, seed=seed).random(n)
    return box[:, 0] + u * (box[:, 1] - box[:, 0])


# ------------------------------------------------------------ dedup and classify
def canonical(rates: np.ndarray) -> np.ndarray:
    """Mirror image (all rates negated) counts as the same gait: make rate 1 >= 0."""
    rates = np.atleast_2d(rates)
    sign = np.where(rates[:, :1] < 0, -1.0, 1.0)
    return rates * sign


def deduplicate(params: np.ndarray, tol: float = 1e-6):
    """Group equal solutions (relative tolerance on the rates, mirror images merged).

    Returns (representatives (K, P), labels (N,) in 0..K-1, counts (K,)).
    """
    params = np.asarray(params)
    if len(params) == 0:
        return params, np.zeros(0, int), np.zeros(0, int)
    x = canonical(params.copy())
    reps: list[np.ndarray] = []
    labels = np.empty(len(x), int)
    for i, row in enumerate(x):
        if reps:
            R = np.asarray(reps)
            d = np.max(np.abs(R - row) / (1.0 + np.abs(row)), axis=1)
            j = int(np.argmin(d))
            if d[j] <= tol:
                labels[i] = j
                continue
        reps.append(row)
        labels[i] = len(reps) - 1
    counts = np.bincount(labels, minlength=len(reps))
    return np.asarray(reps), labels, counts


def _progress_bar(total: int, stream=sys.stderr):
    t0 = time.perf_counter()

    def show(done, total_, n_conv):
        dt = time.perf_counter() - t0
        rate = done / dt if dt > 0 else 0.0
        frac = done / max(total_, 1)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        stream.write(
            f"\r[{bar}] {done}/{total_} guesses, {n_conv} converged, {rate:.0f} guesses/s "
        )
        if done >= total_:
            stream.write("\n")
        stream.flush()

    return show


# ------------------------------------------------------------------ search API
@dataclasses.dataclass
class SearchResult:
    """A deduplicated, classified batched search.

    batch: per-guess results; labels: (N,) index into `solutions` (-1: not converged or not
    confirmed by the polish); solutions: list of dicts (polished rates, residual, class data).
    """

    batch: BatchResult
    guesses: np.ndarray
    labels: np.ndarray
    solutions: list
    elapsed_s: float

    def summary(self) -> dict:
        return {
            "n_guesses": int(len(self.guesses)),
            "n_converged": int(np.sum(self.batch.converged)),
            "n_distinct": len(self.solutions),
            "elapsed_s": self.elapsed_s,
            "devices": self.batch.devices,
            "strategy": self.batch.strategy,
            "compile_s": self.batch.compile_s,
            "codes": self.batch.counts(),
            "solutions": self.solutions,
        }


def classify(model: Chain, gait: Gait, sol, report: dict) -> dict:
    """Forward progress, turns of the support link, over-the-top swings, flips in flight."""
    from ._stride import VERIFY, VERIFY_SAMPLES, _segment

    n = model.n
    p = np.asarray(sol.params)
    t_rel = float(sol.half.t_release)
    y0 = jnp.concatenate([jnp.zeros(n), jnp.asarray(p[:n])])
    # the same program as the verification's pinned phase (no extra compile)
    _, ys, _, _, _ = _segment(model, False, y0, 0.0, t_rel, VERIFY, VERIFY_SAMPLES)
    ys = np.asarray(ys)
    rate1 = ys[:, n]
    turns = int(np.sum(np.sign(rate1[1:]) != np.sign(rate1[:-1])))
    if not gait.ricochet:
        turns = max(turns, gait.crossing)
    over = bool(np.max(np.abs(ys[:, 0])) > np.pi)
    flips = 0
    if gait.ricochet:
        ref = model.torso_index() if model.has_torso else 0
        ysec = np.asarray(sol.half.y_section)
        rot = 2 * abs(float(ysec[2 + ref]) - float(ys[-1, ref]))
        flips = int(np.floor((rot + 1e-9) / (2 * np.pi)))
    forward = bool(report["stride_length"] is not None and report["stride_length"] > 1e-3)
    return {
        "forward": forward,
        "turns": turns,
        "over_the_top": over,
        "flips": flips,
        "gibbon_like": forward and not over and flips == 0 and turns <= 1,
    }


def search(
    model: Chain,
    gait: Gait,
    guesses,
    *,
    release_deg: float | None = None,
    settings: SearchSettings = SearchSettings(),
    devices=None,
    progress: Callable | None = None,
    dedup_tol: float = 1e-6,
    max_distinct: int = 200,
) -> SearchResult:
    """Newton from every guess, then deduplicate (mirror images merged), polish every
    distinct root with `solve` at full accuracy, verify and classify it.
    """
    from ._report import solution_report
    from ._solve import solve

    t0 = time.perf_counter()
    guesses = np.asarray(guesses, float)
    batch = batch_newton(
        model,
        gait,
        guesses,
        release_deg=release_deg,
        settings=settings,
        devices=devices,
        progress=progress,
    )
    conv = np.flatnonzero(batch.converged)
    reps, lab, counts = deduplicate(batch.params[conv][:, : model.n], tol=1e-5)
    labels = np.full(len(guesses), -1)
    order = np.argsort(-counts)[:max_distinct]
    solutions, polished = [], []
    for j in order:
        sol = solve(model, gait, reps[j], release_deg=release_deg)
        if not bool(sol.converged):
            continue
        rates = canonical(np.asarray(sol.params[: model.n]))[0]
        same = [
            i
            for i, q in enumerate(polished)
            if np.max(np.abs(rates - q) / (1 + np.abs(q))) <= dedup_tol
        ]
        if same:  # two batch clusters polished to one root
            k = same[0]
            solutions[k]["count"] += int(counts[j])
            labels[conv[lab == j]] = k
            continue
        if not np.allclose(rates, np.asarray(sol.params[: model.n])):
            sol = solve(model, gait, rates, release_deg=release_deg)  # the mirror image
        report = solution_report(model, gait, sol, strides=1)
        entry = {
            "rates": [float(x) for x in np.asarray(sol.params[: model.n])],
            "residual": report["residual"],
            "crossing": gait.crossing if not gait.ricochet else None,
            "release_deg": release_deg,
            "stride_length": report["stride_length"],
            "stride_period": report["stride_period"],
            "section_time": report["section_time"],
            "energy": report["energy"],
            "kinetic_energy_mid_swing": float(mid_swing_kinetic_energy(model, rates)[0]),
            "count": int(counts[j]),
            **classify(model, gait, sol, report),
        }
        labels[conv[lab == j]] = len(solutions)
        solutions.append(entry)
        polished.append(rates)
    return SearchResult(batch, guesses, labels, solutions, time.perf_counter() - t0)
