"""The multipliers of a linear map J of a Hamiltonian system's section (`floquet`): what
kind they are (hyperbolic, parabolic, elliptic), their Krein signs, and how far J is from
symplectic reciprocity and mirror reversibility.  Plain NumPy on J: no dynamics here."""

from __future__ import annotations

import math

import numpy as np


def omega(m: int) -> np.ndarray:
    """The standard symplectic matrix [[0, I], [-I, 0]] of size 2m."""
    eye, zero = np.eye(m), np.zeros((m, m))
    return np.block([[zero, eye], [-eye, zero]])


def multiplier_kind(mu: np.ndarray, tol: float) -> tuple[str, str]:
    """(kind, stability) of multipliers `mu` (`stability.floquet`'s module docstring says how)."""
    mags = np.abs(mu)
    if mu.size and np.any(np.abs(mags - 1.0) > tol):
        return "hyperbolic", ("unstable" if np.max(mags) > 1.0 + tol else "asymptotically stable")
    if mu.size and np.any(np.minimum(np.abs(mu - 1.0), np.abs(mu + 1.0)) <= math.sqrt(tol)):
        return "parabolic", "marginal"
    return "elliptic", "neutral"


def krein_signs(J: np.ndarray, tol: float) -> tuple[np.ndarray, list[int]]:
    """Eigenvalues of J and each one's Krein sign: +1 / -1 for a non-real multiplier on the
    unit circle, sign Im(conj(v)^T Omega v), 0 for the others (off the circle or real)."""
    mu, vecs = np.linalg.eig(J)
    om = omega(J.shape[0] // 2)
    out = []
    for k in range(mu.size):
        on_circle = abs(abs(mu[k]) - 1.0) <= tol and abs(mu[k].imag) > math.sqrt(tol)
        v = vecs[:, k]
        out.append(int(np.sign(np.imag(v.conj() @ om @ v))) if on_circle else 0)
    return mu, out


def reciprocity_error(mu: np.ndarray) -> float:
    """max_k min_{j != k} |mu_k mu_j - 1|: 0 when the multipliers come in pairs (mu, 1/mu)."""
    if mu.size < 2:
        return 0.0
    prods = np.abs(mu[:, None] * mu[None, :] - 1.0) + np.diag(np.full(mu.size, np.inf))
    return float(np.max(np.min(prods, axis=1)))


def reversibility_error(J: np.ndarray) -> float:
    """max |J R J R - I| with R = diag(-I, I) (theta -> -theta, p -> p): 0 when the map is
    reversible under mirror + time reversal at the gait."""
    m = J.shape[0] // 2
    R = np.diag(np.concatenate([-np.ones(m), np.ones(m)]))
    return float(np.max(np.abs(J @ R @ J @ R - np.eye(2 * m)))) if m else 0.0


def trivial_multipliers(J_full: np.ndarray, mu: np.ndarray) -> dict:
    """How the trivial multipliers were removed, and their values in the full-state map
    (the full spectrum less the reduced multipliers, matched one by one)."""
    full = list(np.linalg.eigvals(J_full))
    for m in mu:
        full.pop(int(np.argmin([abs(f - m) for f in full])))
    rest = sorted(full, key=abs)
    return {
        "method": "reduced to the section theta_1 = 0 and the energy level E: coordinates "
        "z = (theta_2..theta_n, p_2..p_n), p = M(theta) dtheta; J = d(project o stride o "
        "lift)/dz by jax.jacfwd",
        "removed": ["time shift (the section)", "energy (the level E)"],
        "full_state_multipliers": [
            [float(np.real(f)), float(np.imag(f))] for f in np.linalg.eigvals(J_full)
        ],
        "time_shift_multiplier": float(np.real(rest[0])) if rest else None,
        "energy_multiplier": float(np.real(rest[-1])) if rest else None,
        "energy_multiplier_error": float(abs(rest[-1] - 1.0)) if rest else None,
    }
