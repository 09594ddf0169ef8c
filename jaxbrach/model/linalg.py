"""Small dense linear algebra for mass matrices, unrolled at trace time (no LAPACK calls
inside integrator loops), and the constant bases of compliant joints."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

# Largest system solved by the unrolled Cholesky below; bigger ones go to LAPACK.
_UNROLL_MAX = 12


def solve_spd(M: Float[Array, "n n"], b: Float[Array, " n"]) -> Float[Array, " n"]:
    """Solve M x = b for a small symmetric positive definite M (a mass matrix).

    For n <= 12 this is a Cholesky factorisation unrolled at trace time into plain
    arithmetic, which XLA fuses into the surrounding vector field.  `jnp.linalg.solve`
    would call LAPACK (getrf + trsm) through a custom call at every stage of every step;
    on CPU each call takes a global lock, which made the vector field 2-3x slower and
    serialised concurrent programs (two devices ran no faster than one).  Under `vmap`
    the unrolled form is elementwise over the batch, which also suits GPUs.  It costs
    compile time, though (a five-link Dopri8 solve: +3.3 s), so single solves keep LAPACK
    (`Integrator(mass_solve=...)`).
    """
    n = M.shape[-1]
    if n > _UNROLL_MAX:
        return jnp.linalg.solve(M, b)
    return cholesky_solve(cholesky_unrolled(M), b)


def cholesky_unrolled(M):
    """The Cholesky factor of a small SPD matrix as a nested list of scalars (trace time)."""
    n = M.shape[-1]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = jnp.sqrt(M[j, j] - sum(L[j][k] ** 2 for k in range(j)))
        L[j][j] = d
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum(L[i][k] * L[j][k] for k in range(j))) / d
    return L


def cholesky_solve(L, b):
    n = len(L)
    y = []
    for i in range(n):
        y.append((b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return jnp.stack(x)


def sparse_matmul(C: np.ndarray, X):
    """C @ X for a constant sparse C (NumPy) as sums of X's rows (fusible elementwise ops)."""
    out = []
    for row in C:
        terms = [X[k] if row[k] == 1.0 else row[k] * X[k] for k in np.flatnonzero(row)]
        out.append(sum(terms[1:], terms[0]) if terms else jnp.zeros_like(X[0]))
    return jnp.stack(out)


def solve_mass(M, b, mass_solve: str):
    return jnp.linalg.solve(M, b) if mass_solve == "lapack" else solve_spd(M, b)


def null_and_right_inverse(D: np.ndarray):
    """N (a basis of D's null space) and R = D^T (D D^T)^-1 for the joints' rate matrix D,
    whose rows are e_outer - e_inner on disjoint pairs: N has e_inner + e_outer per pair and
    unit columns elsewhere, R has (e_outer - e_inner) / 2."""
    nq = D.shape[1]
    paired = set(np.flatnonzero(np.any(D != 0, axis=0)))
    cols = [(np.abs(row) > 0).astype(float) for row in D]
    cols += [np.eye(nq)[i] for i in range(nq) if i not in paired]
    return np.stack(cols, axis=1), D.T / 2.0
