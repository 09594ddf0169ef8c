"""Parameter-derived arrays of a `Chain`, computed once per traced function.

A chain's per-link arrays (lengths, masses, COMs, inertias, the shoulder mass), its mass
levers and the lever sums of its equations of motion are functions of its `params`.  A
plain chain recomputes them at every access; while tracing the vector field (called into
the model dozens of times per stage) tracing and XLA compile paid for every duplicate.
`Chain.materialized()` returns the chain with a `Derived` holding them, computed once; call
it at the top of a traced function that uses the model many times.  The materialized chain
is made inside the trace that uses it and lives only there (never stored in a model that
outlives it), so no array crosses from one trace into another.

A `Derived` also keeps the very parameter objects it was computed from (`source`) and is
used only while the chain's `params` are those same objects (`current`): a chain whose
params were replaced afterwards (`eqx.tree_at`, `dataclasses.replace`) or that went
through a flatten/unflatten into a new trace (new tracers) falls back to recomputing, so a
stale `Derived` is never read.

Module functions of a `Chain` (`chain: eqx.Module` below); the chain's methods of the same
names delegate here: model/chain.py imports this module, never the reverse.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .parameters import state_arrays


class Derived(eqx.Module):
    """What `compute` derives from a chain's params (a pytree: traced with them).

    Fields:
        source: the params' values (the same objects) these were computed from.
        arrays: `parameters.state_arrays`: (lengths, masses, coms, inertias, shoulder_mass).
        total_mass: the chain's mass (kg).
        shoulder: the shoulder's lever vector from the support hand.
        levers: (A, m) of `body_levers`.
        frames: (K, b) of `frame` for the pinned swing and the free flight.
    """

    source: dict
    arrays: tuple
    total_mass: Array
    shoulder: Array
    levers: tuple
    frames: tuple


def compute(chain: eqx.Module) -> Derived:
    """Every derived array of `chain`, from its params (state_arrays called once)."""
    arrays = state_arrays(chain.structure, chain.params)
    sh = shoulder_lever(chain, arrays[0])
    levers = body_levers(chain, arrays, sh)
    frames = (frame(levers, sh, False), frame(levers, sh, True))
    total = jnp.sum(arrays[1]) + arrays[4]
    return Derived(dict(chain.params), arrays, total, sh, levers, frames)


def current(chain: eqx.Module) -> Derived | None:
    """The chain's `Derived` if it was computed from exactly its params, else None."""
    d = chain.derived
    if d is None:
        return None
    src, params = d.source, chain.params
    if src.keys() != params.keys() or any(src[k] is not v for k, v in params.items()):
        return None
    return d


def shoulder_lever(chain: eqx.Module, lengths) -> Float[Array, " n"]:
    """Lever vector of the shoulder from the support hand."""
    mask = np.zeros(chain.n)
    mask[: chain.n_arm] = 1.0
    return lengths * mask


def body_levers(chain: eqx.Module, arrays, sh) -> tuple[Float[Array, "nb n"], Float[Array, " nb"]]:
    """Levers A (bodies x links) of every mass from the support hand, and the masses, from
    `state_arrays` and the shoulder lever `sh` (`Chain.body_levers`)."""
    lengths, masses, coms, _, shoulder_mass = arrays
    n, k = chain.n, chain.n_arm
    rows = []
    for i in range(k):  # support link i, from the hand; lever to its COM
        below = np.zeros(n)
        below[:i] = 1.0
        own = np.zeros(n)
        own[i] = 1.0
        rows.append(lengths * below + (lengths - coms) * own)
    for a, i in enumerate(chain.swing_indices()):
        before = np.zeros(n)
        before[k : k + a] = 1.0
        own = np.zeros(n)
        own[i] = 1.0
        rows.append(sh + lengths * before + coms * own)
    if chain.has_torso:
        own = np.zeros(n)
        own[n - 1] = 1.0
        rows.append(sh + coms * own)
    rows.append(sh)  # the shoulder point mass
    A = jnp.stack(rows)
    m = jnp.concatenate([masses, shoulder_mass[None]])
    return A, m


def frame(levers, sh, free: bool):
    """(K, b): the lever sums of the pinned (about the support hand) or free (about the
    shoulder) equations of motion, K = L^T diag(m) L and b = L^T m."""
    A, m = levers
    L = A - sh[None, :] if free else A
    return L.T @ (m[:, None] * L), L.T @ m


def point_levers(chain: eqx.Module) -> dict[str, Float[Array, " n"]]:
    """Lever vectors (from the support hand) of the named points of the chain."""
    n, k = chain.n, chain.n_arm
    lengths = chain.lengths
    pts: dict[str, Array] = {"support hand": jnp.zeros(n)}
    support_joints = ["support " + j for j in chain.joint_names[::-1][1:]] + ["shoulder"]
    for i in range(k):
        mask = np.zeros(n)
        mask[: i + 1] = 1.0
        pts[support_joints[i]] = lengths * mask
    sh = pts["shoulder"]
    for a, i in enumerate(chain.swing_indices()):
        mask = np.zeros(n)
        mask[k : i + 1] = 1.0
        pts["swing " + chain.joint_names[a]] = sh + lengths * mask
    if chain.has_torso:
        mask = np.zeros(n)
        mask[n - 1] = 1.0
        pts["hips"] = sh + lengths * mask
    A, _ = chain.body_levers()
    for i, name in enumerate(chain.link_names):
        pts[f"com {name}"] = A[i]
    pts["com"] = chain.com_lever()
    return pts
