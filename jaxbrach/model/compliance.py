"""The compliant joint (the five-link elbows): a relative-rotation inertia between two
arm links, J = J_ref (1 - c) / c at compliance c (1 = free pin joint, 0 = locked).

Module functions of a `Chain` (`chain: eqx.Module` below); the chain's methods of the same
names delegate here: model/chain.py imports this module, never the reverse.

Two exact forms of the equations: the direct one (M + J D^T D) q'' = f for c >=
COMPLIANCE_DIRECT_MIN and the null-space Schur one (`compliant_accelerations`) below it.  A
chain's static `elbow_form` picks "direct", "schur" or "cond" (a `lax.cond` on c, both
compiled: for a traced compliance).  `known_form` gives the form of a compliance known on
the host, so that programs where it is held fixed compile only one.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..infra.jit import jit
from .linalg import (
    cholesky_solve,
    cholesky_unrolled,
    null_and_right_inverse,
    solve_spd,
    sparse_matmul,
)
from .parameters import compliance_reference

COMPLIANCE_DIRECT_MIN = 0.05  # compliant joints: the direct form of the equations above this
ELBOW_FORMS = ("cond", "direct", "schur")


def known_form(structure, params: dict, unknowns=()) -> str:
    """The elbow form for a compliance known on the host: "direct" (c >=
    COMPLIANCE_DIRECT_MIN) or "schur" (below); "cond" if c is traced or among `unknowns`
    (names of a `ShootingProblem`'s unknowns), and for a chain without compliant joints."""
    name = structure.compliance_param
    if structure.compliant_joint is None or name is None or name in unknowns:
        return "cond"
    c = params[name]
    if isinstance(c, jax.core.Tracer):
        return "cond"
    return "direct" if float(c) >= COMPLIANCE_DIRECT_MIN else "schur"


def check_form(chain: eqx.Module) -> None:
    """Refuse an unknown form, or the direct form at a concrete c < COMPLIANCE_DIRECT_MIN
    (where it would solve other equations); "schur" and "cond" are exact for every c."""
    form = chain.elbow_form
    if form not in ELBOW_FORMS:
        raise ValueError(f"elbow_form must be one of {ELBOW_FORMS}, got {form!r}")
    s = chain.structure
    if form != "direct" or s.compliant_joint is None:
        return
    c = chain.params[s.compliance_param]
    if not isinstance(c, jax.core.Tracer) and not float(c) >= COMPLIANCE_DIRECT_MIN:
        raise ValueError(
            f"{chain.name}: the direct elbow form needs {s.compliance_param} >= "
            f"{COMPLIANCE_DIRECT_MIN}, got {float(c)} (use 'schur' or 'cond')"
        )


def joint_rates_matrix(chain: eqx.Module, free: bool = False) -> np.ndarray:
    """D (joints x nq): D q' is the relative rate of each compliant joint (one per arm,
    both alike by the hand-swap symmetry); zero rows if there is none."""
    s, k = chain.structure, chain.n_arm
    nq = chain.n + (2 if free else 0)
    off = 2 if free else 0
    if s.compliant_joint is None:
        return np.zeros((0, nq))
    a = s.compliant_joint
    pairs = [(k - 1 - a, k - 2 - a)] + ([(k + a, k + a + 1)] if chain.has_swing_arm else [])
    D = np.zeros((len(pairs), nq))
    for r, (inner, outer) in enumerate(pairs):
        D[r, off + inner], D[r, off + outer] = -1.0, 1.0
    return D


def joint_inertia(chain: eqx.Module):
    """(J, c): the compliant joints' relative-rotation inertia J = J_ref (1 - c) / c
    (inf at c = 0, the locked joint) and the compliance c."""
    c = chain.params[chain.structure.compliance_param]
    j_ref = compliance_reference(chain.structure, chain.params)
    return j_ref * (1 - c) / c, c


def compliant_accelerations(chain: eqx.Module, M, f, free: bool):
    """q'' with a relative-rotation inertia J = J_ref (1 - c)/c at the compliant joints:
    (M + J D^T D) q'' = f, written so that c = 0 (J = inf, locked) is regular.

    With N a basis of D's null space and R = D^T (D D^T)^-1, q'' = N a + R b (b = D q''
    the joints' relative accelerations).  Projected on N and (scaled by c) on R:
        A a + B b = N^T f,   c B^T a + (c C + J_ref (1 - c)) b = c R^T f,
    A = N^T M N, B = N^T M R, C = R^T M R.  Eliminating a leaves the SPD system
        (c (C - B^T A^-1 B) + J_ref (1 - c)) b = c (R^T f - B^T A^-1 N^T f):
    b = 0 at c = 0 (the locked three-link arm), exactly M q'' = f at c = 1 (J = 0).
    Smooth in c on [0, 1], so derivatives with respect to the compliance exist at both
    ends."""
    D = chain.joint_rates_matrix(free)
    N, R = null_and_right_inverse(D)
    c = chain.params[chain.structure.compliance_param]
    j_ref = compliance_reference(chain.structure, chain.params)
    # N and R are constant 0/1/0.5 matrices: their products are written out as sums of
    # rows (`sparse_matmul`), which XLA fuses with the unrolled Cholesky solves into one kernel
    # (dense dots and LAPACK calls per stage made the five-link solve 2-3x slower).
    NtM, RtM = sparse_matmul(N.T, M), sparse_matmul(R.T, M)
    A, B, C = (
        sparse_matmul(N.T, NtM.T).T,
        sparse_matmul(R.T, NtM.T).T,
        sparse_matmul(R.T, RtM.T).T,
    )
    fa, fb = sparse_matmul(N.T, f), sparse_matmul(R.T, f)
    LA = cholesky_unrolled(A)
    AiB = jnp.stack([cholesky_solve(LA, B[:, j]) for j in range(B.shape[1])], axis=1)
    Aifa = cholesky_solve(LA, fa)
    S = c * (C - B.T @ AiB) + j_ref * (1 - c) * jnp.eye(B.shape[1])
    b = solve_spd(S, c * (fb - B.T @ Aifa))
    return sparse_matmul(N, Aifa - AiB @ b) + sparse_matmul(R, b)


def joint_energy(chain: eqx.Module, sq):
    """1/2 J sq for the squared relative rates sq at the compliant joints.  At c = 0 (J = inf)
    it is 0 for sq = 0 and inf otherwise, with finite derivatives (the compliance is made
    safe before the division: no 0 * inf in reverse mode)."""
    c = chain.params[chain.structure.compliance_param]
    c_safe = jnp.where(c > 0, c, 1.0)
    J = compliance_reference(chain.structure, chain.params) * (1 - c_safe) / c_safe
    return jnp.where(c > 0, 0.5 * J * sq, jnp.where(sq == 0, 0.0, jnp.inf))


@jit(store="mass-matrix-zero")  # stored: a warm process loads it (`infra.stored`)
def _mass_matrix_zero(chain: eqx.Module):
    return chain.mass_matrix(jnp.zeros(chain.n))


def preload_mid_swing_mass_matrix(chain: eqx.Module) -> None:
    """Have `mid_swing_mass_matrix`'s program loaded on a background thread (nothing runs)."""
    from ..infra.stored import preload

    preload(_mass_matrix_zero, chain)


def mid_swing_mass_matrix(chain: eqx.Module) -> np.ndarray:
    """M(0) of the pinned chain (all angles 0), as NumPy: one compiled call.  With a
    compliant joint at 0 < c <= 1 it includes J D^T D, so that 1/2 w^T M(0) w is the
    kinetic energy; at c = 0 (locked) only rates with equal rates across the joint
    belong to the model, and for them the term is 0."""
    M = np.asarray(_mass_matrix_zero(chain))
    if chain.structure.compliant_joint is None:
        return M
    J, c = (float(x) for x in chain.joint_inertia())
    D = chain.joint_rates_matrix()
    return M + (J * D.T @ D if c > 0 else 0.0)
