"""A gait simulated stride after stride on the compiled stride map (`stride_map`), from its
own start or a perturbed one, one at a time or a whole grid of perturbations at once.

Outcomes (docs/json.md, "simulate"; `run_outcome`), per run of N strides:

- "failed": an integration failed (exit 1; unlike the other outcomes, which all assume a
  simulation that ran);
- "fell": a stride fell (in flight, no hand holds and none can catch);
- "periodic": every stride's `periodicity_error` (distance from the gait's start state,
  angles mod 2 pi) <= PERIODIC_TOL = 1e-7;
- "missed": the swing hand stopped reaching its hold: the last stride caught nothing while
  the support hand held on (a stride that falls is "fell");
- "bounded": no energy lost (the total `energy_lost` <= LOST_TOL relative to the start
  energy), every last catch made, yet not periodic: the massless-arm models, whose catches
  stay collisionless;
- "settled": energy lost, then near a periodic gait: the last stride caught a new hold and
  its end state repeats the previous stride's end state (`repeat_error`, translated: the
  pinned states compared, angles mod 2 pi) to SETTLED_TOL = 1e-6.  A state that repeats
  loses no more energy, so the motion is then on (or near) a periodic gait, the original or
  another one;
- "decaying": energy lost and not settled: it keeps catching and losing energy.

The outcomes are tested in this order: failed, fell, periodic, missed, bounded, settled,
decaying.  `run_reason` says in a sentence what ended or spoiled the run.  Per run,
`strides_survived` counts the strides from the start that caught a new hold before the
first miss, fall or failure.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import jax
import numpy as np

from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.shooting import initial_state
from ..hybrid.phases import Integrator
from ..infra.pool import cpu_cores, run_pool
from ..model.chain import Chain
from .map import STATUS_NAMES, STATUS_OK, StrideSettings, stride_map, stride_map_batch
from .perturb import Perturbation

PERIODIC_TOL = 1e-7  # a stride repeats the gait when its state is this close (max-abs)
GAIT_TOL = 1e-6  # one stride from a gait's start ends this close to it: the verification's
# periodicity bar (judge.verify.TOLERANCES; tests/test_plastic.py keeps the two equal)
SETTLED_TOL = 1e-6  # ... and its own previous stride's end state (outcome "settled")
LOST_TOL = 1e-12  # energy lost below this (relative to max(|E_start|, 1 J)) counts as none
OUTCOMES = ("periodic", "bounded", "settled", "decaying", "missed", "fell", "failed")
GRID_CHUNK = 64  # largest batch of one compiled grid program (smaller grids: next 2^k)

# Per-stride keys, in the order the CLI prints them (docs/json.md, "simulate").
STRIDE_KEYS = (
    "energy",
    "energy_lost",
    "catch_speed",
    "catch_time",
    "stride_length",
    "periodicity_error",
    "missed",
    "fell",
    "caught",
    "repeat_error",
    "catch_height",
    "clearance",
    "stride_time",
    "energy_jump",
    "energy_drift",
    "hold",
    "status",
)
_FLOATS = ("energy", "energy_lost", "catch_speed", "catch_time", "stride_length")
_FLOATS += ("catch_height", "clearance", "stride_time", "energy_jump", "energy_drift", "hold")


@dataclasses.dataclass
class Simulation:
    """Strides of a simulated gait: `strides` (one dict per stride, `STRIDE_KEYS`),
    `outcome` (`run_outcome`), `ok` (every stride's integration succeeded), `y0` (the gait's
    start state), `start` (the simulated start state: `y0` perturbed), `perturbation` and
    `energy0` (the start's energy, J)."""

    strides: list
    outcome: str
    ok: bool
    y0: np.ndarray
    start: np.ndarray | None = None
    perturbation: Perturbation | None = None
    energy0: float = math.nan

    @property
    def result(self) -> str:
        if self.ok:
            return "simulated"
        bad = next(s["status"] for s in self.strides if s["status"] != "successful")
        return f"integration failed: {bad}"

    @property
    def reason(self) -> str:
        """What ended or spoiled the run, in a sentence (`run_reason`)."""
        return run_reason(self.strides, self.outcome)

    @property
    def energy_lost(self) -> float:
        """Total energy lost in the plastic catches (J)."""
        return float(sum(s["energy_lost"] for s in self.strides if s["caught"]))

    @property
    def strides_survived(self) -> int:
        """Strides from the start that caught a new hold, up to the first miss, fall or
        failed integration."""
        k = 0
        for s in self.strides:
            if not (s["caught"] and s["status"] == "successful"):
                break
            k += 1
        return k

    @property
    def strides_caught(self) -> int:
        return sum(1 for s in self.strides if s["caught"])

    def summary(self) -> dict:
        """One grid point's entry of `simulate --grid`'s `map`."""
        speeds = [s["catch_speed"] for s in self.strides if s["caught"]]
        return {
            "perturbation": self.perturbation.to_dict() if self.perturbation else None,
            "outcome": self.outcome,
            "strides_survived": self.strides_survived,
            "energy_lost": self.energy_lost,
            "strides": len(self.strides),
            "strides_caught": self.strides_caught,
            "strides_missed": sum(1 for s in self.strides if s["missed"]),
            "energy_start": self.energy0,
            "energy_end": self.strides[-1]["energy"] if self.strides else math.nan,
            "max_catch_speed": max(speeds) if speeds else None,
            "result": self.result,
        }


def state_error(model: Chain, y, y0) -> float:
    """Max-abs distance of two pinned states, angles mod 2 pi."""
    n = model.n
    d = np.asarray(y, float) - np.asarray(y0, float)
    d[:n] = d[:n] - 2 * np.pi * np.round(d[:n] / (2 * np.pi))
    return float(np.max(np.abs(d)))


def run_outcome(strides: list, ok: bool, energy0: float | None = None) -> str:
    """The outcome of a run (the module docstring); `energy0`: the start energy (J) that
    LOST_TOL is relative to (default: the first stride's energy before its catch)."""
    if not ok:
        return "failed"
    if any(s["fell"] for s in strides):
        return "fell"
    if all(s["periodicity_error"] <= PERIODIC_TOL for s in strides):
        return "periodic"
    if strides and not strides[-1]["caught"]:
        return "missed"
    if energy0 is None:
        energy0 = strides[0]["energy"] + strides[0]["energy_lost"] if strides else 0.0
    lost = sum(s["energy_lost"] for s in strides if s["caught"])
    if lost <= LOST_TOL * max(abs(energy0), 1.0):
        return "bounded"
    last = strides[-1]
    if last["caught"] and last["repeat_error"] <= SETTLED_TOL:
        return "settled"
    return "decaying"


def run_reason(strides: list, outcome: str) -> str:
    """One sentence: what ended or spoiled a run of `outcome` (`run_outcome`'s label)."""
    n = len(strides)
    if not strides:
        return "no stride was simulated"
    if outcome == "failed":
        k, s = next((k, s) for k, s in enumerate(strides, 1) if s["status"] != "successful")
        return f"stride {k}'s integration failed ({s['status']})"
    if outcome == "fell":
        k = next(k for k, s in enumerate(strides, 1) if s["fell"])
        return f"stride {k} fell: in flight, no hold within reach of either hand"
    if outcome == "periodic":
        worst = max(s["periodicity_error"] for s in strides)
        return f"all {n} stride(s) came back to the gait within {worst:.1e} (<= {PERIODIC_TOL:g})"
    lost = sum(s["energy_lost"] for s in strides if s["caught"])
    if outcome == "missed":
        k = max((j for j, s in enumerate(strides, 1) if s["caught"]), default=0)  # last catch
        since = f"after stride {k}'s catch" if k else "from the first stride on"
        return (
            f"the swing hand stopped reaching its hold {since} ({n - k} stride(s) without a "
            "catch); the support hand still holds"
        )
    worst = max(s["periodicity_error"] for s in strides)
    if outcome == "bounded":
        return (
            f"every catch was collisionless (no energy lost); the state stays within "
            f"{worst:.1e} of the gait without repeating it"
        )
    last = strides[-1]
    speed = max(s["catch_speed"] for s in strides if s["caught"])
    if outcome == "settled":
        return (
            f"the catches lost {lost:.2e} J (fastest {speed:.2e} m/s), then stride {n} "
            f"repeated the one before within {last['repeat_error']:.1e} (<= {SETTLED_TOL:g})"
        )
    return (
        f"the catches lost {lost:.2e} J over {n} stride(s) (fastest {speed:.2e} m/s) and "
        f"stride {n} did not repeat the one before ({last['repeat_error']:.1e} > "
        f"{SETTLED_TOL:g})"
    )


def _record(model: Chain, r, i, y_in, ref) -> dict:
    """One stride's dict from a (batched, NumPy) StrideResult `r`, member `i` (None: not
    batched); `y_in` the stride's start state, `ref` the gait's."""

    def get(k):
        v = getattr(r, k)
        return v if i is None else v[i]

    status = int(get("status"))
    rec = {k: float(get(k)) for k in _FLOATS}
    for k in ("missed", "fell", "caught"):
        rec[k] = bool(get(k))
    rec["status"] = STATUS_NAMES[status]
    good = status == STATUS_OK and not rec["fell"]
    rec["periodicity_error"] = state_error(model, get("y"), ref) if good else math.inf
    rec["repeat_error"] = state_error(model, get("y"), y_in) if good else math.inf
    return {k: rec[k] for k in STRIDE_KEYS}


def grid_gait_arrays(model: Chain, gait: Gait, rates, release):
    n = model.n
    rates = np.asarray(rates, float)
    if rates.shape != (n,):
        raise ValueError(f"{model.name} needs {n} rates, got {rates.shape[0]}")
    if gait.ricochet and release is None:
        raise ValueError("a ricochet gait needs its release angle")
    return rates, {"ricochet": gait.ricochet, "release": release if gait.ricochet else 0.0}


def simulate_gait(
    model: Chain,
    gait: Gait,
    rates,
    release: float | None = None,
    strides: int = 3,
    y0=None,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
    perturbation: Perturbation | None = None,
    on_stride: Callable[[int, dict], None] | None = None,
) -> Simulation:
    """Simulate `strides` strides of a gait from its mid-swing start (all angles 0, `rates`),
    from that start perturbed (`perturbation`), or from `y0`; `release` is theta_rel (rad)
    for ricochet.  `on_stride(k, record)` is called as stride k (0-based) finishes (the
    command line's progress line, and what an interrupt keeps).

    Each stride's `periodicity_error` is measured against the gait's start state, its
    `repeat_error` against the stride's own start; the simulation stops at a fall or a
    failed integration (a miss goes on: the support hand still holds)."""
    model, gait = as_model(model), as_gait(gait)
    rates, kw = grid_gait_arrays(model, gait, rates, release)
    ref = np.asarray(initial_state(model, rates))
    if perturbation is not None:
        y0 = perturbation.start(model, rates)
    y = ref if y0 is None else np.asarray(y0, float)
    start, hold, out, ok, e0 = y, 0.0, [], True, None
    for k in range(strides):
        r = stride_map(model, y, hold, settings=settings, integ=integ, **kw)
        r = jax.tree_util.tree_map(np.asarray, r)
        if e0 is None:  # the start's energy, computed in the compiled stride
            e0 = float(r.energy_start)
        rec = _record(model, r, None, y, ref)
        out.append(rec)
        if on_stride is not None:
            on_stride(k, rec)
        if rec["status"] != "successful":
            ok = False
            break
        if rec["fell"]:
            break
        y, hold = r.y, float(r.hold)
    if e0 is None:  # no stride asked for
        e0 = float(model.energy(np.asarray(start)))
    return Simulation(out, run_outcome(out, ok, e0), ok, ref, start, perturbation, e0)


class NotAGait(ValueError, RuntimeError):
    """A start that is not a gait of its model: one stride of the stride map from it does
    not come back within GAIT_TOL, its symmetry residual is too large, or its record says
    its solve did not converge.  A ValueError (bad input at the API's edge) and, for the
    callers of `jb.floquet` that caught its RuntimeError before, a RuntimeError.

    Attributes:
        what: why it is not a gait (one sentence, without what to do about it).
        error: how far one stride from the start ends from it (max-abs, angles mod 2 pi;
            inf where the stride fails, falls or misses its catch; NaN: not measured).
        residual: the symmetry residual or the one its record gives (None: not known).
    """

    def __init__(self, what: str, error: float = math.nan, residual: float | None = None):
        super().__init__(what)
        self.what, self.error, self.residual = what, error, residual

    @classmethod
    def of(cls, model: Chain, gait: Gait, why: str, error=math.nan, residual=None) -> NotAGait:
        """ "not a gait of the MODEL model (GAIT): WHY", the one wording of every check."""
        words = gait.kind + (f", crossing {gait.crossing}" if gait.crossing != 1 else "")
        return cls(f"not a gait of the {model.name} model ({words}): {why}", error, residual)


def gait_error(model: Chain, gait: Gait, rates, release: float | None = None) -> float:
    """How far one stride of the stride map from the gait's mid-swing start (all angles 0,
    `rates`; `release` in rad for ricochet) ends from that start (max-abs, angles mod
    2 pi), as `simulate_gait` simulates it: <= GAIT_TOL for a gait; inf where the stride
    fails, falls or misses its catch."""
    sim = simulate_gait(model, gait, rates, release, strides=1)
    s = sim.strides[0]
    if s["status"] != "successful" or s["fell"] or not s["caught"]:
        return math.inf
    return s["periodicity_error"]


def check_gait(model: Chain, gait: Gait, rates, release: float | None = None) -> float:
    """`gait_error` where it is within GAIT_TOL; else `NotAGait` (what it says names the
    model, the gait and the error, not yet what to do: each caller says that)."""
    err = gait_error(model, gait, rates, release)
    if not err <= GAIT_TOL:
        ends = "fails to come back (no catch, a fall or a failed integration)"
        if math.isfinite(err):
            ends = f"ends {err:.2g} from it (a gait: <= {GAIT_TOL:g})"
        why = f"one stride of the stride map from its mid-swing start {ends}"
        raise NotAGait.of(model, gait, why, err)
    return err


def grid_batch_size(n: int, chunk: int) -> int:
    return min(chunk, 1 << max(n - 1, 0).bit_length())


GRID_STRATEGIES = ("auto", "map", "vmap")


def grid_strategy(strategy: str = "auto", platform: str | None = None) -> str:
    """How a grid's batch steps a stride: "map" (member by member through `stride_map`,
    the one-stride program, each active member alone: the CPU default), "vmap" (the whole
    batch in one vmapped program, `stride_map_batch`, every member running as long as
    the slowest: the accelerators' default), or "auto" (by `platform`, default JAX's
    default backend).  Measured on the 2-core CPU (benchmarks/bench_simulate.py): 64
    two-link points of 3 strides 1.27 s "map" against 3.90 s "vmap", 64 five-link
    ricochet points 1.13 s against 4.67 s; "map" also compiles nothing that every
    `simulate`'s start check has not (the vmapped program: 29-36 s for each batch size)."""
    if strategy == "auto":
        return "map" if (platform or jax.default_backend()) == "cpu" else "vmap"
    if strategy not in GRID_STRATEGIES:
        raise ValueError(f"strategy must be 'auto', 'map' or 'vmap', got {strategy!r}")
    return strategy


def simulate_many(
    model: Chain,
    gait: Gait,
    rates,
    release: float | None,
    perturbations: list[Perturbation],
    strides: int = 3,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
    chunk: int = GRID_CHUNK,
    progress=None,
    strategy: str = "auto",
) -> list[Simulation]:
    """`simulate_gait` for many perturbed starts at once (the engine of `jb.simulate_grid`):
    a chunk of starts stepped stride by stride, each member stopping at its own fall or
    failure (a code, never the chunk's end), `strategy` (`grid_strategy`) saying how: one
    compiled vmapped program for the chunk (`stride_map_batch`; chunks hold `chunk`
    starts, fewer: the next power of two, padded by repeating the last start), or each
    member through the one-stride program (`stride_map`; nothing padded).

    `progress(points, points_total, stride, strides)`, if given, is called after every
    stride of every chunk (`points`: the starts in the chunks begun so far).  Returns one
    `Simulation` per perturbation, in order."""
    rates, kw = grid_gait_arrays(model, gait, rates, release)
    ref = np.asarray(initial_state(model, rates))
    strategy = grid_strategy(strategy)
    if not perturbations:
        return []
    starts = np.stack([p.start(model, rates) for p in perturbations])
    total, bs = len(perturbations), grid_batch_size(len(perturbations), chunk)
    sims: list[Simulation] = []
    for lo in range(0, total, bs):
        ys = starts[lo : lo + bs]
        m = ys.shape[0]
        if strategy == "vmap":
            ys = np.concatenate([ys, np.repeat(ys[-1:], bs - m, axis=0)])

        def report(k, done=lo + m):
            if progress is not None:
                progress(done, total, k, strides)

        def step(ys, holds, active):
            return _stride_rows(model, ys, holds, active, strategy, settings, integ, kw)

        records = _run_chunk(model, ys, strides, step, ref, m, report)
        for j, (recs, ok, e0) in enumerate(records):
            p = perturbations[lo + j]
            sims.append(Simulation(recs, run_outcome(recs, ok, e0), ok, ref, ys[j], p, e0))
    return sims


def _stride_rows(model, ys, holds, active, strategy, settings, integ, kw) -> list:
    """One stride of every member of a chunk: a NumPy StrideResult per member (None where
    "map" skipped an inactive one; "vmap" runs them all).  "map" runs as many strides at
    once as the process has cores (`infra.pool`), after the first alone (it loads or
    builds the program)."""
    if strategy == "vmap":
        r = stride_map_batch(model, ys, holds, settings=settings, integ=integ, **kw)
        r = jax.tree_util.tree_map(np.asarray, r)
        return [jax.tree_util.tree_map(lambda v, j=j: v[j], r) for j in range(ys.shape[0])]
    todo = np.flatnonzero(active)

    def one(i):
        j = todo[i]
        r = stride_map(model, ys[j], holds[j], settings=settings, integ=integ, **kw)
        return jax.tree_util.tree_map(np.asarray, r)

    rows: list = [None] * ys.shape[0]
    if len(todo):
        rows[todo[0]] = one(0)
        workers = max(1, min(cpu_cores(), len(todo) - 1))
        for i, r in run_pool(lambda i: one(i + 1), len(todo) - 1, workers):
            rows[todo[i + 1]] = r
    return rows


def _run_chunk(model, ys, strides, step, ref, m, report):
    """Strides of one chunk (`step(ys, holds, active)`: `_stride_rows`); returns
    [(records, ok, start energy)] for its first `m` members."""
    ys, holds = np.array(ys, float), np.zeros(ys.shape[0])
    records = [[] for _ in range(m)]
    active, ok = np.ones(m, bool), np.ones(m, bool)
    energy0 = np.full(m, math.nan)
    for k in range(strides):
        rows = step(ys, holds, np.concatenate([active, np.zeros(len(ys) - m, bool)]))
        for j in np.flatnonzero(active):
            r = rows[j]
            if k == 0:
                energy0[j] = float(r.energy_start)
            rec = _record(model, r, None, ys[j], ref)
            records[j].append(rec)
            if rec["status"] != "successful":
                ok[j] = active[j] = False
            elif rec["fell"]:
                active[j] = False
        for j, r in enumerate(rows):
            if r is not None:
                ys[j], holds[j] = r.y, r.hold
        report(k + 1)
        if not active.any():
            break
    return list(zip(records, ok, energy0.tolist(), strict=True))


def finite_or_none(x):
    """JSON-ready: non-finite floats as None."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
