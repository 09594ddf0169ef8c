"""The search: batched Newton, then dedup, polish, verification and classification."""

from __future__ import annotations

import dataclasses
import threading
import time
import warnings
from collections.abc import Callable

import numpy as np

from ..gait.gaits import Gait
from ..model.chain import Chain
from .batch import CONVERGED, DEDUP_BATCH_TOL, BatchResult, SearchSettings, batch_newton
from .classify import classify_root, has_mirror, mirror
from .dedup import Deduplicator, deduplicate
from .guesses import mid_swing_kinetic_energy

REPR_ROWS = 8  # distinct gaits listed by a SearchResult's repr
VERIFY_STRIDES = 1  # strides simulated to verify (and measure) each distinct root
# The verification's warm-up runs its programs on a throwaway stride (any values compile the
# same programs; only shapes, dtypes and the gait matter): the first guess, made tame.
WARM_RATES_CLIP = 10.0  # rad/s: its rates (NaN -> 0) clipped to +-this
WARM_T_RELEASE = 0.05  # s: release time of the throwaway stride
WARM_T_SECTION = 0.1  # s: its section time (after the release)


# ------------------------------------------------------------------ search API
@dataclasses.dataclass
class SearchResult:
    """A deduplicated, classified batched search.

    Attributes:
        batch: per-guess results (`BatchResult`: params, residual, steps, code, ...).
        guesses: (N, P) the guesses.
        labels: (N,) index into `solutions` (-1: not converged or not confirmed by the
            polish).
        solutions: list of dicts (polished rates, residual, stride length, energy, class
            data; the keys of `jaxbrach search --json`).
        elapsed_s: wall time (s).
        model, gait, release_deg: what was searched (None where not recorded).

    `print(result)` gives a short table; `to_records()` one dict per guess (for
    `pandas.DataFrame(result.to_records())`); `code_names` the per-guess result names.
    """

    batch: BatchResult
    guesses: np.ndarray
    labels: np.ndarray
    solutions: list
    elapsed_s: float
    model: Chain | None = None
    gait: Gait | None = None
    release_deg: float | None = None

    def summary(self) -> dict:
        """The search in numbers (the `jaxbrach search --json` keys, solutions included)."""
        return {
            "n_guesses": int(len(self.guesses)),
            "n_converged": int(np.sum(self.batch.converged)),
            "n_distinct": len(self.solutions),
            "n_verified": sum(bool(s.get("verified")) for s in self.solutions),
            "elapsed_s": self.elapsed_s,
            "devices": self.batch.devices,
            "workers": self.batch.workers,
            "strategy": self.batch.strategy,
            "compile_s": self.batch.compile_s,
            "codes": self.batch.counts(),
            "solutions": self.solutions,
        }

    @property
    def code_names(self) -> np.ndarray:
        """(N,) the result name of each guess ("successful", "no_section", ...)."""
        from ..solver.results import RESULT_NAMES

        return np.asarray(RESULT_NAMES, dtype=object)[np.asarray(self.batch.code, int)]

    def to_records(self) -> list[dict]:
        """One dict per guess: `guess` (rates, and release), `result` (name), `label` (index
        into `solutions`, -1 for none), the converged `rates` (else None), `residual`,
        `steps`.  `pandas.DataFrame(result.to_records())` makes a table of it."""
        names = self.code_names
        conv = np.asarray(self.batch.converged)
        n = self.guesses.shape[1] if self.guesses.ndim == 2 else 0
        return [
            {
                "guess": [float(x) for x in self.guesses[i]],
                "result": str(names[i]),
                "label": int(self.labels[i]),
                "rates": [float(x) for x in self.batch.params[i, :n]] if conv[i] else None,
                "residual": float(self.batch.residual[i]),
                "steps": int(self.batch.steps[i]),
            }
            for i in range(len(self.guesses))
        ]

    def __repr__(self) -> str:
        what = "search" if self.model is None else f"{self.model.name} {self.gait.kind} search"
        if self.release_deg is not None:
            what += f" at {self.release_deg:g} deg"
        lines = [
            f"SearchResult: {what}: {len(self.guesses)} guesses, "
            f"{int(np.sum(self.batch.converged))} converged, {len(self.solutions)} distinct "
            f"roots ({sum(bool(s.get('verified')) for s in self.solutions)} verified gaits) in "
            f"{self.elapsed_s:.1f} s"
        ]
        for k, sol in enumerate(self.solutions[:REPR_ROWS]):
            rates = ", ".join(f"{r:.6g}" for r in sol["rates"])
            extra = "".join(
                f", {key} {sol[key]:.4g}" for key in ("stride_length", "energy") if key in sol
            )
            flag = (
                "" if sol.get("verified", True) else "  NOT VALID: " + "; ".join(sol["violations"])
            )
            lines.append(f"  [{k}] rates ({rates}), count {sol.get('count', '?')}{extra}{flag}")
        if len(self.solutions) > REPR_ROWS:
            lines.append(f"  ... {len(self.solutions) - REPR_ROWS} more (result.solutions)")
        lines.append("  codes: " + ", ".join(f"{k} {v}" for k, v in self.batch.counts().items()))
        return "\n".join(lines)


def warm_verification(model: Chain, gait: Gait, guesses, release_deg) -> None:
    """Run the verification's programs once on a throwaway input, so that they are traced
    and compiled (the results are discarded).  A failure here only costs time: the
    programs then compile when the verification first runs them; it is reported as a
    RuntimeWarning (the verification itself reports its own errors)."""
    from ..judge.verify import verify_gait
    from ..solver.solve import make_params
    from ..stride.reconstruct import simulate_strides

    if len(guesses) == 0:
        return  # nothing to search, nothing to verify
    try:
        row = np.nan_to_num(np.asarray(guesses[0], float))  # NaN -> 0, +-inf -> +-huge
        row = np.clip(row, -WARM_RATES_CLIP, WARM_RATES_CLIP)
        p0, _ = make_params(model, gait, row, release_deg)
        simulate_strides(
            model, gait, np.asarray(p0), WARM_T_RELEASE, WARM_T_SECTION, strides=VERIFY_STRIDES
        )
        n = model.n
        p0 = np.asarray(p0, float)
        if on_stride_map(gait):
            verify_gait(model, gait, p0[:n], p0[n] if gait.ricochet else None, strides=1)
    except Exception as e:  # noqa: BLE001  (a warm-up only: any failure just costs time)
        warnings.warn(
            f"jaxbrach.searcher: warming up the verification's programs failed "
            f"({type(e).__name__}: {e}); they compile when the verification runs instead",
            RuntimeWarning,
            stacklevel=2,
        )


def on_stride_map(gait: Gait) -> bool:
    """Whether the search's roots are verified on the JAX stride map: where it follows the
    gait's rule (`judge.verify.unfollowed`) and the release parameter is an angle (a
    search released by rate keeps no release state per root); else on the sampled
    reconstruction."""
    from ..judge.verify import unfollowed

    return unfollowed(gait) is None and (not gait.ricochet or gait.release_on == "angle")


def _entry(model: Chain, gait: Gait, batch: BatchResult, i: int, release_deg, count: int):
    """A search result: polished member i of `batch`, verified over VERIFY_STRIDES strides
    of the JAX stride map (`judge.verify.verify_gait`) and classified on one sampled
    stride.  Of a mirror pair (where the mirror is a root of the same problem:
    `classify_root.has_mirror`) the forward-travelling member is reported (stride length > 0)."""
    from ..stride.reconstruct import simulate_strides

    n = model.n
    p = np.asarray(batch.params[i], float)
    t_r, t_s = batch.t_release[i], batch.t_section[i]
    rec = simulate_strides(model, gait, p, t_r, t_s, strides=VERIFY_STRIDES)
    if rec.stride_length < 0 and has_mirror(gait):  # the same times, mirrored motion
        p = mirror(model, p)
        rec = simulate_strides(model, gait, p, t_r, t_s, strides=VERIFY_STRIDES)
    from ..judge.verify import on_reconstruction, stride_map_first, verify_gait, violations

    if on_stride_map(gait):
        m = verify_gait(model, gait, p[:n], p[n] if gait.ricochet else None, VERIFY_STRIDES)
        m["verified_on"] = "stride map"
    else:  # see on_stride_map: tried there (crossing > 1), else the reconstruction verifies
        m = stride_map_first(model, gait, p, VERIFY_STRIDES, float(batch.residual[i]), t_s)
        if m is None or m["verified_on"] != "stride map":
            m = {**rec.metrics(), "verified_on": on_reconstruction(gait, m)}
    failed = violations({**m, "residual": float(batch.residual[i])})
    return {
        "rates": [float(x) for x in p[:n]],
        "residual": float(batch.residual[i]),
        "verified": not failed,
        "violations": failed,
        "verified_on": m["verified_on"],
        "crossing": gait.crossing if not gait.ricochet else None,
        "release_deg": release_deg,
        "stride_length": m["stride_length"],
        "stride_period": m["stride_period"],
        "section_time": float(t_s),
        "energy": m["energy"],
        "kinetic_energy_mid_swing": float(mid_swing_kinetic_energy(model, p[:n])[0]),
        "energy_drift": m["energy_drift"],
        "catch_speed": m["catch_speed"],
        "periodicity_error": m["periodicity_error"],
        "catch_height": m["catch_height"],
        "max_hand_height": m["max_hand_height"],
        "count": count,
        **classify_root(model, gait, rec),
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
    done: dict | None = None,
    on_chunk: Callable | None = None,
) -> SearchResult:
    """Newton from every guess, then deduplicate (mirror images merged), polish every
    distinct root at tight tolerances (the same compiled program: Tsit5 at 1e-12, max
    |residual| <= 1e-10), verify it over one simulated stride and classify_root it
    (`finish_search`).

    Arguments:
        model: the chain (or its name).
        gait: the gait (or its name).
        guesses: (N, n) mid-swing rates (1/s), e.g. `energy_phase_grid` or `box_sample`.
        release_deg: the ricochet release angle (degrees), held fixed.
        settings: the batch's Newton, integrator and layout settings.
        devices: the JAX devices to use (default: all of the default backend).
        progress: called as chunks finish (done, total, converged[, distinct]).
        dedup_tol: roots closer than this (max-norm of the rates) are one gait.
        max_distinct: at most this many distinct gaits are polished and reported.
        done: finished chunks to skip (a resumed search, `searcher.progress`).
        on_chunk: called as each chunk finishes (`batch_newton`).

    Returns:
        A `SearchResult` (`print` it for a summary).
    """
    from ..gait.inputs import as_gait, as_model

    t0 = time.perf_counter()
    model, gait = as_model(model), as_gait(gait)
    model = model.with_known_compliance()  # held fixed: one elbow form compiled
    guesses = np.asarray(guesses, float)
    # Trace and compile the verification's programs on another thread once the batch
    # program is traced (XLA compiles and batch runs release the GIL): ~2 s of CPU time in
    # a two-link search.  The polish needs no compile: it runs the batch's program.
    warm = threading.Thread(
        target=warm_verification, args=(model, gait, guesses, release_deg), daemon=True
    )
    try:
        batch = batch_newton(
            model,
            gait,
            guesses,
            release_deg=release_deg,
            settings=settings,
            devices=devices,
            progress=progress,
            on_traced=warm.start,
            done=done,
            on_chunk=on_chunk,
        )
    finally:  # interrupted too: the verification of what was found needs its programs
        if warm.ident is not None:
            warm.join()
    return finish_search(
        model,
        gait,
        guesses,
        batch,
        release_deg=release_deg,
        settings=settings,
        devices=devices,
        dedup_tol=dedup_tol,
        max_distinct=max_distinct,
        t0=t0,
    )


def finish_search(
    model: Chain,
    gait: Gait,
    guesses,
    batch: BatchResult,
    *,
    release_deg: float | None = None,
    settings: SearchSettings = SearchSettings(),
    devices=None,
    dedup_tol: float = 1e-6,
    max_distinct: int = 200,
    t0: float | None = None,
) -> SearchResult:
    """Deduplicate the converged rows of `batch` (the results of `guesses`), polish each
    distinct root, verify and classify_root it: the search's second half (also run on the
    finished chunks of an interrupted search)."""
    t0 = time.perf_counter() if t0 is None else t0
    model = model.with_known_compliance()
    conv = np.flatnonzero(batch.converged)
    merge = has_mirror(gait)  # a fixed-angle ricochet's mirror is no root: kept apart
    reps, lab, counts = deduplicate(batch.params[conv][:, : model.n], DEDUP_BATCH_TOL, merge)
    labels = np.full(len(guesses), -1)
    order = np.argsort(-counts, kind="stable")[:max_distinct]
    solutions = []
    if len(order):
        pol = batch_newton(
            model,
            gait,
            reps[order],
            release_deg=release_deg,
            settings=settings.polishing(),
            devices=devices,  # the same devices: the batch's compiled program
        )
        polished = Deduplicator(dedup_tol, merge)
        for k, j in enumerate(order):
            if pol.code[k] != CONVERGED:  # a batch cluster that does not polish: dropped
                continue
            label = polished.add(pol.params[k : k + 1, : model.n])[0]
            if label < len(solutions):  # two batch clusters polished to one root
                solutions[label]["count"] += int(counts[j])
            else:
                solutions.append(_entry(model, gait, pol, k, release_deg, int(counts[j])))
            labels[conv[lab == j]] = label
    elapsed = time.perf_counter() - t0
    return SearchResult(batch, guesses, labels, solutions, elapsed, model, gait, release_deg)
