"""Many families at once: every member's step control on the host (a `Walker` each), their
corrector calls batched into one `vmap`ped program per step.

Members that share one problem (the same model parameters, gait and unknowns: e.g. every
gait a search found, continued in the release angle) go through `correct_many` together;
finished members ride along on a copy of an active member's arguments, so the batch keeps
its size and the program compiles once.  Fold and branch-point location and the solve at
the target run per member on the one-family corrector.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.problem import ShootingProblem
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..solver.newton import Newton
from .branch import Walker
from .corrector import CORRECTOR, Metric, Step, correct_one
from .family import Family
from .points import Continuation
from .run import Prepared, finish, param_range, prepare


@jit
def correct_many(
    problem: ShootingProblem,
    x_pred,
    a,
    b,
    tau_ref,
    point,
    metric: Metric,
    newton: Newton = CORRECTOR,
    integ: Integrator = Integrator(),
) -> Step:
    """`corrector.correct` over a batch (leading axis of every argument but the problem)."""

    def one(xp, aa, bb, tr, pt, m):
        return correct_one(problem, xp, aa, bb, tr, pt, m, newton, integ)

    return jax.vmap(one)(x_pred, a, b, tau_ref, point, metric)


def _key(prep: Prepared):
    fol = prep.follower
    return (
        fol.problem.gait,
        fol.problem.unknowns,
        tuple(sorted(fol.problem.model.parameters().items())),
    )


def _run_group(preps: Sequence[Prepared], settings: Continuation) -> list:
    walkers = [
        Walker(
            p.follower, p.first, settings, p.target, param_range(p.model, p.param), p.gait.ricochet
        )
        for p in preps
    ]
    problem, integ = preps[0].follower.problem, preps[0].integrator
    points = jnp.stack([p.follower.point for p in preps])
    metric = jax.tree.map(lambda *xs: jnp.stack(xs), *[p.follower.metric for p in preps])
    while True:
        args = [None if w.done else w.propose() for w in walkers]
        live = [k for k, a in enumerate(args) if a is not None]
        if not live:
            break
        filled = [a if a is not None else args[live[0]] for a in args]
        x_pred, a, b, tau = (np.stack([np.asarray(f[i], float) for f in filled]) for i in range(4))
        steps = correct_many(
            problem,
            jnp.asarray(x_pred),
            jnp.asarray(a),
            jnp.asarray(b),
            jnp.asarray(tau),
            points,
            metric,
            CORRECTOR,
            integ,
        )
        steps = jax.tree.map(np.asarray, steps)
        for k in live:
            walkers[k].accept(jax.tree.map(lambda v, k=k: v[k], steps))
    return [w.branch() for w in walkers]


def continue_many(
    members: Sequence[tuple],
    param: str,
    to: float | None = None,
    *,
    settings: Continuation = Continuation(),
    integrator: Integrator = Integrator(),
) -> list[Family | Exception]:
    """Continue many gaits in one parameter at once.  `members`: (model, gait, point)
    triples.  Returns one `Family` per member, in order, or the exception (ValueError,
    RuntimeError) that stopped that member's start."""
    preps: list = []
    for model, gait, point in members:
        try:
            preps.append(prepare(model, gait, point, param, to, (), settings, integrator))
        except (ValueError, RuntimeError) as e:  # that member only: the others go on
            preps.append(e)
    groups: dict = {}
    for k, p in enumerate(preps):
        if isinstance(p, Prepared):
            groups.setdefault(_key(p), []).append(k)
    out: list = list(preps)
    for idx in groups.values():
        branches = _run_group([preps[k] for k in idx], settings)
        for k, br in zip(idx, branches, strict=True):
            out[k] = finish(preps[k], br)
    return out
