"""Symmetry conditions derived from the chain's structure (docs/physics.md, "The symmetry
conditions").

M ("mirror + time reversal"): theta -> -theta, dtheta -> dtheta.
S ("swap the hands"): the support arm becomes the swing arm and vice versa,
each link's direction reversed (angle + pi), rates carried over; the torso
is unchanged.  A stride is symmetric and periodic when it starts in Fix(M)
(all angles zero) and reaches Fix(S o M) at the section.  Writing out
Fix(S o M) = {S(M(x)) = x} pair by pair gives the conditions below; links
whose partner is not in the state (a massless swing arm) give none.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..model.chain import Chain
from ..model.swap import swap_pairs, wrap


def self_symmetric(chain: Chain) -> tuple[int, ...]:
    """Links that S maps to themselves (the torso)."""
    t = chain.torso_index()
    return () if t is None else (t,)


def swap_map(chain: Chain):
    """S as (permutation, angle offset in units of pi) over the state links.

    Links whose partner is virtual map to themselves with offset 0 and are not
    used in conditions.
    """
    perm = list(range(chain.n))
    offset = [0.0] * chain.n
    for a, b in swap_pairs(chain):
        perm[a], perm[b] = b, a
        offset[a] = offset[b] = 1.0
    return tuple(perm), tuple(offset)


def fix_conditions(chain: Chain, theta, dtheta):
    """Residual of Fix(S o M) at a state: zero iff the state is S o M symmetric."""
    res = []
    for a, b in swap_pairs(chain):
        res.append(wrap(theta[a] + theta[b] - jnp.pi))
    for a, b in swap_pairs(chain):
        res.append(dtheta[a] - dtheta[b])
    for t in self_symmetric(chain):
        res.append(wrap(theta[t]))
    return jnp.stack(res) if res else jnp.zeros((0,))


def condition_labels(chain: Chain) -> list[str]:
    """Human-readable conditions in the notation of docs/physics.md (1-based link numbers).

    Arguments:
        chain: the model.

    Returns:
        One label per symmetry condition, in the residual's order (e.g. "θ1 + θ2 = π").
    """
    pairs = swap_pairs(chain)
    out = [f"θ{a + 1} + θ{b + 1} = π" for a, b in pairs]
    out += [f"θ̇{a + 1} = θ̇{b + 1}" for a, b in pairs]
    out += [f"θ{t + 1} = 0" for t in self_symmetric(chain)]
    return out


def n_conditions(chain: Chain) -> int:
    return 2 * len(swap_pairs(chain)) + len(self_symmetric(chain))


def continuous_section_uses_rate(chain: Chain) -> bool:
    """Which scalar serves as the continuous-contact section.

    On Fix(S o M) the swing hand's horizontal velocity vanishes and its vertical
    velocity is 2 * (d/dt of the shoulder height) = 2 sum_support l_j sin(theta_j) dtheta_j.
    With a one-link support arm that is 2 l sin(theta_1) dtheta_1: the section is
    the k-th zero of dtheta_1 (docs/physics.md, "Sections and conditions").  With a longer
    support arm it does not
    factor, and the section is the k-th zero of the shoulder's vertical velocity.
    """
    return chain.n_arm == 1


def section_label(chain: Chain, gait: str) -> str:
    if gait == "ricochet":
        return "ẏ_shoulder = 0 (flight apex)"
    return "θ̇1 = 0" if continuous_section_uses_rate(chain) else "ẏ_shoulder = 0 (swing)"


def apply_sm(chain: Chain, theta, dtheta):
    """(S o M)(theta, dtheta): mirror + time reversal, then swap the hands.

    theta' = P(-theta) + pi c, dtheta' = P dtheta (P the swap permutation, c its offsets).
    In flight, the state at t_s - s maps to the state at t_s + s (with the shoulder's x
    mirrored about its apex value and its vertical speed reversed): the second half of a
    stride rebuilt from the first.  S is an involution, so in the pinned (continuous)
    case, where the new hand holds after the section, the second half in the new hand's
    labels is M of the first, time reversed.
    """
    perm, offset = swap_map(chain)
    perm = np.asarray(perm)
    theta_new = -jnp.asarray(theta)[perm] + jnp.pi * jnp.asarray(offset)
    return wrap(theta_new), jnp.asarray(dtheta)[perm]
