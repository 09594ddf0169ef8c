"""Searching for asymmetric collisionless gaits with the whole-stride formulation
(`whole_stride`): random guesses, a batched damped Newton, deduplication, a symmetry test
of every root and its verification by the stride map with a located catch
(`jaxbrach.stride.map`).

Guesses: a random pinned state on the section theta_1 = 0 (theta_2 uniform in (-pi, pi],
the other angles in (-pi/2, pi/2), a random rate direction scaled to a total energy drawn
from a range, dtheta_1 > 0: forward travel) and phase durations read off the motion: the
time of the swing hand's highest point within a horizon, forward for the catch (after a
random pinned time T_p for ricochet) and backward from the section for T_b (continuous
contact: the old support hand was on the ceiling at rest there; ricochet: T_b is T_p times
a random factor in [0.5, 2]).  The batch is solved at loose tolerances, every converged
root polished at the default (Dopri8 at 1e-13, max |residual| <= 1e-10) and deduplicated.

Symmetry of a root's *orbit* (not only of its representative z): the stride is symmetric
when its pinned arc passes through Fix(M) (all angles 0; the pinned arc of one hold is
mapped onto itself by the reversing symmetry, so it holds a fixed point), so
`orbit_symmetry` takes the smallest max |theta_j| over every theta_1 = 0 crossing of the
pinned arc, forward and backward from the section (a stride that crosses the section more
than once is judged at every crossing).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from ..hybrid import stages as st
from ..hybrid.phases import Integrator, run_for_duration
from ..infra.jit import jit
from ..model.chain import Chain
from ..model.swap import wrap
from ..searcher.dedup import Deduplicator
from ..searcher.layout import padded_chunk
from ..stride.map import STATUS_OK, stride_map
from .newton import LevenbergMarquardt, solve_whole_stride_batch
from .shooting import WholeStride, mirror, summary

BATCH_LM = LevenbergMarquardt(max_steps=30, residual_tol=1e-7, rtol=math.inf, atol=math.inf)
"""The batch's settings: the residual test alone at 1e-7 (the polish takes the roots on)."""
BATCH_INTEGRATOR = Integrator(solver=diffrax.Tsit5(), rtol=1e-9, atol=1e-9, max_steps=1024)
"""The batch's integration: Tsit5 at 1e-9, a step cap for the wild guesses."""
DEDUP_TOL = 1e-6  # polished roots of one gait agree to this (max relative, z)
SYMMETRIC_TOL = 1e-8  # rad: an orbit through Fix(M) to this is symmetric
PERIODIC_TOL, SPEED_TOL, CLEARANCE_TOL = 1e-8, 1e-8, 1e-9  # the stride map's bars


def random_sections(model: Chain, n: int, rng, energy) -> np.ndarray:
    """Random pinned states on the section theta_1 = 0 at random total energies.

    Arguments:
        model: the chain.
        n: the number of states.
        rng: a NumPy `Generator`.
        energy: (LO, HI) range of the total energy (J; the ceiling is the zero of potential).

    Returns:
        (n, 2n) states (theta, dtheta) with theta_1 = 0 and dtheta_1 > 0.
    """
    k = model.n
    swing = set(model.swing_indices())
    out = []
    while len(out) < n:
        half = np.array([np.pi if j in swing else np.pi / 2 for j in range(1, k)])
        theta = np.concatenate([[0.0], rng.uniform(-half, half)])
        e = rng.uniform(*energy)
        v = float(model.energy(jnp.concatenate([jnp.asarray(theta), jnp.zeros(k)])))
        if e <= v:
            continue
        d = rng.normal(size=k)
        M = np.asarray(model.mass_matrix(jnp.asarray(theta)))
        d *= math.sqrt(2.0 * (e - v) / float(d @ M @ d))
        d *= 1.0 if d[0] > 0 else -1.0
        out.append(np.concatenate([theta, d]))
    return np.asarray(out)


@jit
def _peak_times(model: Chain, ys, durations, free: bool, samples: int, integ: Integrator):
    """Per state: the time in (0, |duration|] (sign kept) of the swing hand's highest point
    on `samples` steps, and that height."""
    kin = st.Kin.of(model)
    taus = jnp.linspace(0.0, 1.0, samples + 1)[1:]

    def one(y0, T):
        sol = run_for_duration(model, free, y0, T, integ, diffrax.SaveAt(ts=taus))
        h = jax.vmap(lambda y: st.swing_hand(kin, y, free)[0])(sol.ys)
        h = jnp.where(jnp.isfinite(h), h, -jnp.inf)
        i = jnp.argmax(h)
        return taus[i] * T, h[i]

    return jax.vmap(one)(ys, durations)


def random_guesses(
    problem: WholeStride, n: int, seed: int = 0, energy=(-30.0, 45.0), horizon: float = 1.0
) -> np.ndarray:
    """Seeded random guesses of the unknowns z (module docstring).

    Arguments:
        problem: the whole-stride problem.
        n: the number of guesses.
        seed: the random seed (the same seed gives the same guesses).
        energy: (LO, HI) range of the total energy (J).
        horizon: the longest phase read off the motion (s).

    Returns:
        (n, k) unknowns.
    """
    if n == 0:
        return np.zeros((0, problem.n_unknowns))
    rng = np.random.default_rng(seed)
    model = problem.model
    x0 = random_sections(model, n, rng, energy)
    integ = Integrator(solver=diffrax.Tsit5(), rtol=1e-6, atol=1e-6, max_steps=512)
    H = np.full(n, horizon)
    if problem.ricochet:
        tp = rng.uniform(0.02, 0.25, n)
        y_rel = jax.vmap(model.release)(_flows(model, x0, tp, integ))
        tf, _ = _peak_times(model, y_rel, H, True, 100, integ)
        times = np.stack([tp, np.asarray(tf), tp * rng.uniform(0.5, 2.0, n)], axis=1)
    else:
        tc, _ = _peak_times(model, jnp.asarray(x0), H, False, 100, integ)
        tb, _ = _peak_times(model, jnp.asarray(x0), -H, False, 100, integ)
        times = np.stack([np.asarray(tc), -np.asarray(tb)], axis=1)
    return np.concatenate([x0[:, 1:], times], axis=1)


def seeded_guesses(problem: WholeStride, seeds, n: int, seed: int = 0, spread=(0.01, 0.3)):
    """Guesses around known gaits: each seed z perturbed entrywise by u * scale, u uniform in
    [-a, a] with a log-uniform in `spread`, scale 1 for angles, |rate| for rates and the
    duration for times (so the larger perturbations explore well away from the seed).

    Arguments:
        problem: the whole-stride problem.
        seeds: (S, k) unknowns of known gaits (e.g. `whole_stride.from_symmetric`).
        n: the number of guesses (spread evenly over the seeds).
        seed: the random seed.
        spread: (LO, HI) range of the relative perturbation size.

    Returns:
        (n, k) unknowns.
    """
    rng = np.random.default_rng(seed)
    seeds = np.atleast_2d(np.asarray(seeds, float))
    k = problem.model.n
    base = seeds[np.arange(n) % len(seeds)]
    scale = np.concatenate([np.ones((n, k - 1)), np.abs(base[:, k - 1 :])], axis=1)
    size = np.exp(rng.uniform(*np.log(spread), size=(n, 1)))
    return base + size * scale * rng.uniform(-1.0, 1.0, size=base.shape)


@jit
def _flows(model, ys, durations, integ):
    from .shooting import flow

    return jax.vmap(lambda y, T: flow(model, False, y, T, integ)[0])(jnp.asarray(ys), durations)


def _solve_chunks(problem, z0s, lm, integ, chunk: int, progress=None):
    """`solve_whole_stride_batch` over fixed-size chunks (the last padded: one program),
    one after another (two chunks in parallel threads hung in XLA's `BlockUntilReady`
    with every XLA thread idle: not understood, so no threads).  Returns (z,
    residual_max, code) arrays."""
    z0s = np.asarray(z0s, float)
    n = len(z0s)
    starts = list(range(0, n, chunk))
    done = [0]

    def run(s):
        pad, real = padded_chunk(z0s, s, chunk, fill=None)  # the last row repeated
        sol = solve_whole_stride_batch(problem, jnp.asarray(pad), lm, integ)
        out = (np.asarray(sol.value), np.asarray(sol.residual_max), np.asarray(sol.result._value))
        done[0] += real
        if progress is not None:
            progress(done[0], n)
        return tuple(a[:real] for a in out)

    parts = [run(s) for s in starts]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def images(problem: WholeStride, z) -> np.ndarray:
    """The four unknowns of one gait up to the reflections: z; P z, the spatial mirror
    travelling the other way (theta -> -theta, rates -> -rates, the same times); M z, the
    mirrored, time-reversed stride (`whole_stride.mirror`); and P M z.

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.

    Returns:
        (4, k) unknowns.
    """
    k = problem.model.n
    z = np.asarray(z, float)
    m = np.asarray(mirror(problem, jnp.asarray(z)))
    flip = np.concatenate([-np.ones(2 * k - 1), np.ones(len(z) - 2 * k + 1)])
    return np.stack([z, flip * z, m, flip * m])


def deduplicate(problem: WholeStride, zs, tol: float = DEDUP_TOL):
    """Group equal roots: the same gait within `tol` (max over entries of |a - b| / (1 + |b|),
    angles mod 2 pi), up to the reflections (`images`: a gait travelling the other way,
    or run backwards, is the same gait; an asymmetric gait and its mirror image are one).
    The search's `Deduplicator`, with this distance.

    Arguments:
        problem: the whole-stride problem.
        zs: (N, k) roots.
        tol: the relative tolerance.

    Returns:
        (representatives (K, k), labels (N,) into them).
    """
    n_angles = problem.model.n - 1

    def distance(x, reps):  # (len(x), len(reps)): the nearest of each row's images
        out = np.empty((len(x), len(reps)))
        for i, z in enumerate(x):
            d = images(problem, z)[:, None, :] - reps[None, :, :]
            d[..., :n_angles] = np.asarray(wrap(d[..., :n_angles]))
            out[i] = np.min(np.max(np.abs(d) / (1.0 + np.abs(reps[None])), axis=-1), axis=0)
        return out

    dd = Deduplicator(tol, distance=distance, key=lambda rows: rows)
    labels = dd.add(np.asarray(zs, float).reshape(-1, np.shape(zs)[-1]))
    reps = dd.reps if dd.reps is not None else np.zeros((0, np.shape(zs)[-1]))
    return reps, labels


def orbit_symmetry(problem: WholeStride, z, samples: int = 400) -> dict:
    """The distance of a root's orbit from Fix(M): the smallest max_j distance of theta_j from
    {0, pi} (mod 2 pi; theta = -theta there) over
    the theta_1 = 0 crossings of its pinned arc (the backward piece from the section to the
    catch and the forward pinned piece to the catch or release), crossings located by
    bisection on the dense solution.

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns (a root).
        samples: grid points per piece on which crossings are bracketed.

    Returns:
        {"crossings": number of theta_1 = 0 crossings on the arc (the section counts once),
        "distance": the smallest max-abs angle there (rad)}.
    """
    n = problem.model.n
    z = np.asarray(z, float)
    x0 = np.concatenate([[0.0], z[: 2 * n - 1]])
    best, count = _fix_m_distance(x0[:n]), 1
    for T in (float(z[2 * n - 1]), -float(z[-1])):
        sol = _dense(problem.model, jnp.asarray(x0), jnp.asarray(T))  # traced: one program
        if sol.result != diffrax.RESULTS.successful:
            raise RuntimeError(
                f"orbit_symmetry: the pinned arc over {T:.6g} s could not be integrated "
                f"({sol.result}); is z a root of the whole-stride problem?"
            )
        taus = np.linspace(0.0, 1.0, samples + 1)[1:]
        th1 = np.sin(np.asarray(jax.vmap(sol.evaluate)(jnp.asarray(taus)))[:, 0])
        for i in np.flatnonzero(np.sign(th1[:-1]) != np.sign(th1[1:])):
            a, b = taus[i], taus[i + 1]
            for _ in range(60):
                c = 0.5 * (a + b)
                same = np.sign(np.sin(float(sol.evaluate(c)[0]))) == np.sign(th1[i])
                a, b = (c, b) if same else (a, c)
            theta = np.asarray(sol.evaluate(0.5 * (a + b))[:n])
            best, count = min(best, _fix_m_distance(theta)), count + 1
    return {"crossings": count, "distance": best}


def _fix_m_distance(theta) -> float:
    """max_j (distance of theta_j, j >= 2, from {0, pi} mod 2 pi): Fix(M) is theta = -theta
    mod 2 pi, so a link pointing straight up is in it too."""
    return float(np.max(np.abs(np.asarray(wrap(2.0 * jnp.asarray(theta[1:]))))) / 2.0)


DENSE_INTEGRATOR = Integrator(solver=diffrax.Dopri8(), rtol=1e-12, atol=1e-12, max_steps=8192)
"""`orbit_symmetry`'s dense pinned arcs, on which the section crossings are bisected."""


@jit
def _dense(model, x0, T):
    return run_for_duration(model, False, x0, T, DENSE_INTEGRATOR, diffrax.SaveAt(dense=True))


def verify(problem: WholeStride, zs, summaries: list[dict]) -> list[dict]:
    """Each root simulated over one stride by the stride map with a located catch
    (`stride_map`, released at the root's own theta_rel), against the bars of docs/physics.md,
    "What a found gait must satisfy":
    periodic to 1e-8, catch speed <= 1e-8, no hand above the ceiling (1e-9), the located
    catch at the root's catch time and the stride's period.

    Arguments:
        problem: the whole-stride problem.
        zs: (K, k) roots.
        summaries: their `whole_stride.summary` dicts.

    Returns:
        One dict per root: the stride map's numbers, "catch_verified" (the located catch is
        the root's, at zero speed, no hand above the ceiling up to the stride map's end,
        energy conserved) and "verified" (that, and the stride map's stride periodic with
        the root's period).  The stride map ends a stride at the first theta_1 = 0
        crossing after the catch, and takes a swing back through the vertical as a miss:
        a root whose pinned arc crosses the section more than once (`orbit_symmetry`) can
        only be catch-verified.
    """
    if len(zs) == 0:
        return []
    model = problem.model
    n = model.n
    x0 = np.concatenate([np.zeros((len(zs), 1)), np.asarray(zs)[:, : 2 * n - 1]], axis=1)
    out = []
    for x, s in zip(x0, summaries):  # one release angle per root
        rel = math.radians(s.get("release_deg", 0.0))
        r = stride_map(model, x, 0.0, ricochet=problem.ricochet, release=rel)
        r = jax.tree_util.tree_map(np.asarray, r)
        catch_t = sum(s["times"][:-1])
        rec = {
            "status_ok": bool(r.status == STATUS_OK) and bool(r.caught) and not bool(r.missed),
            "periodicity_error": float(r.periodicity_error),
            "catch_speed": float(r.catch_speed),
            "clearance": float(r.clearance),
            "catch_time_error": abs(float(r.catch_time) - catch_t),
            "period_error": abs(float(r.stride_time) - s["period"]),
            "energy_error": abs(float(r.energy) - float(r.energy_start)),
        }
        rec["catch_verified"] = bool(
            rec["status_ok"]
            and rec["catch_speed"] <= SPEED_TOL
            and rec["clearance"] <= CLEARANCE_TOL
            and rec["catch_time_error"] <= 1e-8
            and rec["energy_error"] <= 1e-9 * max(1.0, abs(s["energy"]))
        )
        rec["verified"] = bool(
            rec["catch_verified"]
            and rec["periodicity_error"] <= PERIODIC_TOL
            and rec["period_error"] <= 1e-8
        )
        out.append(rec)
    return out


def _polish(problem, zs, chunk):
    """The batch's roots at the default tolerances (Dopri8 at 1e-13, residual <= 1e-10)."""
    if len(zs) == 0:
        return np.zeros((0, problem.n_unknowns)), np.zeros(0), np.zeros(0, int)
    return _solve_chunks(problem, zs, LevenbergMarquardt(), Integrator(), chunk)


def _classify(problem: WholeStride, reps) -> list[dict]:
    """Summary, orbit symmetry and stride-map verification of each distinct root."""
    sums = [summary(problem, z) for z in reps]
    checks = verify(problem, reps, sums)
    out = []
    for z, s, c in zip(reps, sums, checks):
        orb = orbit_symmetry(problem, z)
        s = {**s, **{f"orbit_{k}": v for k, v in orb.items()}, "stride_map": c}
        s["symmetric"] = bool(orb["distance"] <= SYMMETRIC_TOL)
        s["mirror_distance"] = float(np.max(np.abs(np.asarray(mirror(problem, z)) - z)))
        s["verified"] = c["verified"]
        out.append(s)
    return out


def search_asymmetric(
    problem: WholeStride,
    n: int = 1000,
    *,
    seed: int = 0,
    energy=(-30.0, 45.0),
    seeds=None,
    seeded: float = 0.5,
    spread=(0.01, 0.3),
    chunk: int = 50,
    progress: Callable | None = None,
) -> dict:
    """Search a model for collisionless gaits without assuming symmetry: seeded random
    guesses (`random_guesses`), the batched damped Newton (`BATCH_LM`, `BATCH_INTEGRATOR`),
    every converged root polished at the default tolerances and deduplicated, and every
    distinct root classified: its orbit's symmetry (`orbit_symmetry`) and the stride map's
    verification (`verify`).  Roots with a phase shorter than 1 ms or a stride shorter than
    1 mm (the degenerate strides: both hands on one hold) are counted apart.

    Arguments:
        problem: the whole-stride problem.
        n: the number of guesses.
        seed: the guesses' random seed.
        energy: (LO, HI) range of the random guesses' total energy (J).
        seeds: (S, k) unknowns of known gaits to perturb (`seeded_guesses`), or None.
        seeded: the fraction of the guesses made around the seeds (with seeds given).
        spread: the seeded guesses' range of relative perturbation sizes.
        chunk: guesses per compiled batch.
        progress: called as batches finish (done, total).

    Returns:
        A dict: "table" (guesses, seeded, converged (and of the seeded and the random
        guesses), polished, degenerate, distinct, symmetric, asymmetric, verified,
        multi_crossing (roots whose pinned arc crosses the section more than once) and of
        those catch_verified_multi_crossing (`verify`), verified_symmetric,
        verified_asymmetric), "codes" (per result
        name), "roots" (one dict per distinct root), "elapsed_s" and the settings.
    """
    from ..hybrid.results import RESULT_NAMES

    t0 = time.perf_counter()
    n_seeded = 0 if seeds is None else int(round(seeded * n))
    z0s = random_guesses(problem, n - n_seeded, seed, energy)
    if n_seeded:
        z0s = np.concatenate([seeded_guesses(problem, seeds, n_seeded, seed, spread), z0s])
    source = np.array(["seeded"] * n_seeded + ["random"] * (n - n_seeded))
    zb, _, codes = _solve_chunks(problem, z0s, BATCH_LM, BATCH_INTEGRATOR, chunk, progress)
    ok = codes == 0
    zp, rp, cp = _polish(problem, zb[ok], chunk)
    good = (cp == 0) & (rp <= 1e-10)
    zp = zp[good]
    sums = [summary(problem, z) for z in zp]
    degenerate = np.array(
        [min(s["times"]) < 1e-3 or abs(s["stride_length"]) < 1e-3 for s in sums], bool
    )
    reps, _ = deduplicate(problem, zp[~degenerate])
    roots = _classify(problem, reps)
    sym = [r["symmetric"] for r in roots]
    ver = [r["verified"] for r in roots]
    multi = [r["orbit_crossings"] > 1 for r in roots]
    caught = [r["stride_map"]["catch_verified"] for r in roots]
    table = {
        "guesses": int(n),
        "seeded": int(n_seeded),
        "converged": int(ok.sum()),
        "converged_seeded": int((ok & (source == "seeded")).sum()),
        "converged_random": int((ok & (source == "random")).sum()),
        "polished": int(good.sum()),
        "degenerate": int(degenerate.sum()),
        "distinct": len(roots),
        "symmetric": int(sum(sym)),
        "asymmetric": int(len(sym) - sum(sym)),
        "verified": int(sum(ver)),
        "multi_crossing": int(sum(multi)),
        "catch_verified_multi_crossing": int(sum(c and m for c, m in zip(caught, multi))),
        "verified_symmetric": int(sum(v and s for v, s in zip(ver, sym))),
        "verified_asymmetric": int(sum(v and not s for v, s in zip(ver, sym))),
    }
    names, counts = np.unique(codes, return_counts=True)
    return {
        "model": problem.model.name,
        "kind": problem.kind,
        "release_deg": None if problem.release is None else math.degrees(float(problem.release)),
        "seed": seed,
        "energy": list(energy),
        "table": table,
        "codes": {RESULT_NAMES[int(c)]: int(k) for c, k in zip(names, counts)},
        "roots": roots,
        "elapsed_s": time.perf_counter() - t0,
    }
