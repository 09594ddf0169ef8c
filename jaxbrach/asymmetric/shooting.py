"""Whole-stride shooting that does not assume symmetry: are collisionless gaits of the
massive-hand chains necessarily symmetric?  (`gait/shooting.py` starts in Fix(M), all
angles 0, and shoots half a stride; here nothing is assumed but the phases.)

**Section and unknowns.**  The stride is cut at Sigma = {theta_1 = 0} (the support arm
straight down during the pinned swing).  The unknowns are the rest of the pinned state
there, x0 = (0, theta_2..theta_n, dtheta_1..dtheta_n) (2n - 1 numbers), and the phase
durations (fixed-time integrations, no events: the residual is smooth and `jax.jacfwd`
exact; a phase is one diffrax solve over tau in [0, 1] of T f(y)):

- continuous contact: z = (theta_2..n, dtheta_1..n, T_c, T_b), 2n + 1 unknowns;
- ricochet:           z = (theta_2..n, dtheta_1..n, T_p, T_f, T_b), 2n + 2 unknowns;

T_c (continuous) the pinned swing from Sigma to the catch, T_p (ricochet) the pinned swing
from Sigma to the release and T_f the flight to the catch; T_b the pinned swing on the new
hold from the catch to the section, integrated backwards from x0 (forward and backward
shooting from Sigma: two short solves instead of one long chain; the same roots).

**Conditions** (SI units; `condition_labels`):

- catch (3): the forward end y_f (pinned: still on the old hold; ricochet: in flight) has
  the swing hand on the new hold's ceiling at rest: height 0 and velocity (0, 0);
- matching (2n): the hand swap S of y_f (`hybrid.stages.swap_massive`: support link i <->
  its swing partner, angles + pi, rates exchanged) equals y_bk = phi_{-T_b}(x0), angles
  mod 2 pi.  Periodicity through the swap, translated by the stride length (the hold x
  moves with the hand that caught; the pinned states are relative to the hold);
- ricochet with a held release angle theta_rel (`WholeStride.release`): s theta_1 = theta_rel
  at the release (s the sign of dtheta_1 at Sigma, the direction of travel), 1 more.  With
  `release` None the release time is free and theta_rel is whatever the root has (the
  support hand leaves the ceiling at zero velocity at any time: the release of a
  collisionless gait is not a condition).

**Count.**  Total energy is conserved by every phase and by a swap at zero hand velocity,
so E(y_bk) = E(S y_f) given the catch conditions: one equation is implied by the others (one
left null vector of the Jacobian J).  Continuous: 2n + 3 equations, 2n + 2 independent, in
2n + 1 unknowns: *overdetermined by one*.  Ricochet, release free: 2n + 3 equations,
2n + 2 independent, in 2n + 2 unknowns: square; with theta_rel held: 2n + 4 in 2n + 2,
overdetermined by one.  The symmetric gaits solve these systems anyway, because their
symmetry lowers the count: n + 1 unknowns (the mid-swing rates and the section time) for
n + 1 conditions (Fix(S o M), n, and the hand's vertical velocity, 1; on Fix(S o M) the hand
is on the ceiling and its horizontal velocity vanishes by symmetry) for continuous contact;
n + 1 unknowns (rates, theta_rel) for n conditions (a one-parameter family in theta_rel)
for ricochet.  So: a continuous-contact gait without symmetry is a codimension-one event
(one equation too many: it happens only at isolated values of one model parameter), as is
an asymmetric ricochet gait at a prescribed theta_rel, while an asymmetric ricochet gait
with a free release would be isolated, with its own theta_rel.

**Why J has full column rank at a generic symmetric gait** (measured by `symmetry_blocks`
in the tests and the benchmark).  The equations are reversible: z_M = (-theta_2..n, dtheta,
times reversed) (`mirror`) is the unknowns of the mirrored, time-reversed stride, and the
catch and matching residuals transform as F(z_M) = G(F(z)) with G smooth, G(0) = 0 and
DG(0) invertible (forward and backward trade places; the swap turns the swing hand's
height and velocity into minus themselves).  At a symmetric root (z_M = z) J Q = DG(0) J,
Q the linear involution z -> z_M, so ker J splits into even (Q v = v) and odd parts.  Even
directions keep the symmetry: the symmetric formulation's, n + 1 (continuous) or n + 2
(ricochet) of them, whose kernel is trivial at an isolated symmetric gait (continuous) and
the family tangent for the free-release ricochet (J has rank 2n + 1 there; the damped
least-squares step converges onto the family).  Odd directions break the symmetry: n of
them (theta_2..n, a time difference) against n + 1 independent equations, so a kernel
there (a symmetry-breaking bifurcation) is codimension two: generically absent, even along
one-parameter families of models (the benchmark measures the odd block's smallest
singular value).  A held theta_rel adds a row varying along the family tangent.  The
solver (`asymmetric.newton`) is damped Gauss-Newton: quadratic at a full-rank root.

A root is *symmetric* when z_M = z (section state in Fix(M), palindromic times:
`symmetry_error`); a stride crossing Sigma several times has one representative z per
crossing, so the search judges the orbit at each (`asymmetric.search.orbit_symmetry`).
"""

from __future__ import annotations

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..hybrid import stages as st
from ..hybrid.phases import Integrator, run_for_duration
from ..infra.jit import jit
from ..model.chain import Chain
from ..model.swap import wrap

KINDS = ("continuous", "ricochet")


class WholeStride(eqx.Module):
    """The whole-stride shooting problem of a massive-hand chain (module docstring).

    Arguments:
        model: the chain (its swing arm must be in the state: two-, three-, five-link).
        kind: "continuous" or "ricochet".
        release: ricochet only: the release angle theta_rel (rad) held by one more condition,
            or None (default): the release time is an unknown like the others.
    """

    model: Chain
    kind: str = eqx.field(static=True)
    release: Float[Array, ""] | None = None

    def __check_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not self.model.has_swing_arm:
            raise ValueError(
                f"{self.model.name}: the whole-stride formulation needs massive hands (a swing "
                "arm in the state); massless-arm models place the arm for free"
            )
        if self.release is not None and self.kind != "ricochet":
            raise ValueError("a release angle is a ricochet condition; give release=None")

    @property
    def ricochet(self) -> bool:
        return self.kind == "ricochet"

    @property
    def n_times(self) -> int:
        return 3 if self.ricochet else 2

    @property
    def n_unknowns(self) -> int:
        return 2 * self.model.n - 1 + self.n_times

    @property
    def n_conditions(self) -> int:
        return 3 + 2 * self.model.n + (1 if self.release is not None else 0)


def unknown_labels(problem: WholeStride) -> list[str]:
    """Names of the unknowns in the order of z.

    Arguments:
        problem: the whole-stride problem.

    Returns:
        ["θ2", ..., "θ̇1", ..., "T_c", "T_b"] (ricochet: "T_p", "T_f", "T_b").
    """
    n = problem.model.n
    times = ["T_p", "T_f", "T_b"] if problem.ricochet else ["T_c", "T_b"]
    return [f"θ{i + 1}" for i in range(1, n)] + [f"θ̇{i + 1}" for i in range(n)] + times


def condition_labels(problem: WholeStride) -> list[str]:
    """Names of the conditions in the order of the residual.

    Arguments:
        problem: the whole-stride problem.

    Returns:
        The labels ("release", "catch height", "catch vx", "catch vy", "match θ1", ...).
    """
    n = problem.model.n
    out = ["release s·θ1 = θ_rel"] if problem.release is not None else []
    out += ["catch height", "catch vx", "catch vy"]
    return out + [f"match θ{i + 1}" for i in range(n)] + [f"match θ̇{i + 1}" for i in range(n)]


def section_state(problem: WholeStride, z) -> Float[Array, " 2n"]:
    """The pinned state x0 on the section (theta_1 = 0) of the unknowns z.

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.

    Returns:
        x0 = (0, theta_2..n, dtheta_1..n).
    """
    n = problem.model.n
    return jnp.concatenate([jnp.zeros(1, z.dtype), z[: 2 * n - 1]])


def times(problem: WholeStride, z) -> Float[Array, " k"]:
    """The phase durations of z.

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.

    Returns:
        (T_c, T_b) or (T_p, T_f, T_b) (s).
    """
    return z[2 * problem.model.n - 1 :]


def flow(model: Chain, free: bool, y0, duration, integ: Integrator):
    """The pinned (free False) or free flow over a fixed duration, as one diffrax solve of
    duration * f(y) over tau in [0, 1] (the duration an ordinary, differentiable argument).

    Arguments:
        model: the chain.
        free: the free flight (True) or the pinned swing.
        y0: the initial state.
        duration: the time to integrate over (s; negative: backwards).
        integ: the integrator settings.

    Returns:
        (state, ok): ok False where the integrator failed.
    """
    sol = run_for_duration(model, free, y0, duration, integ)
    return sol.ys[-1], sol.result == diffrax.RESULTS.successful


class Stride(eqx.Module):
    """The pieces of one whole stride at the unknowns z (arrays).

    Attributes:
        x0: the pinned state on the section (2n).
        y_release: ricochet: the pinned state at the release (x0 for continuous contact).
        y_catch: the forward end: pinned (continuous) or free (ricochet) state at the catch.
        y_back: the pinned state on the new hold just after the catch, phi_{-T_b}(x0).
        hand: the swing hand at the catch: (height, vx, vy, x relative to the old hold).
        ok: every integration succeeded.
    """

    x0: Array
    y_release: Array
    y_catch: Array
    y_back: Array
    hand: Array
    ok: Array


def stride_pieces(problem: WholeStride, z, integ: Integrator) -> Stride:
    """Integrate the stride's phases at the unknowns z (forward from the section to the catch,
    backward from the section to just after the catch).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings.

    Returns:
        A `Stride`.
    """
    model = problem.model
    kin = st.Kin.of(model)
    x0 = section_state(problem, z)
    ts = times(problem, z)
    y_back, ok_b = flow(model, False, x0, -ts[-1], integ)
    if problem.ricochet:
        y_rel, ok_p = flow(model, False, x0, ts[0], integ)
        y_c, ok_f = flow(model, True, model.release(y_rel), ts[1], integ)
        ok = ok_p & ok_f & ok_b
    else:
        y_rel = x0
        y_c, ok_c = flow(model, False, x0, ts[0], integ)
        ok = ok_c & ok_b
    h, _, vel, pos = st.swing_hand(kin, y_c, problem.ricochet)
    hand = jnp.stack([h, vel[0], vel[1], pos[0]])
    return Stride(x0, y_rel, y_c, y_back, hand, ok)


def _swapped(problem: WholeStride, y_catch):
    n = problem.model.n
    if problem.ricochet:
        return st.swap_massive(problem.model, y_catch[2 : n + 2], y_catch[n + 4 :])
    return st.swap_massive(problem.model, y_catch[:n], y_catch[n:])


def direction(x0) -> Float[Array, ""]:
    """The direction of travel s = sign of dtheta_1 on the section (+1 where it is 0).

    Arguments:
        x0: the pinned state on the section.

    Returns:
        +1.0 or -1.0.
    """
    n = x0.shape[0] // 2
    return jnp.where(x0[n] < 0, -1.0, 1.0)


def residual_and_stride(problem: WholeStride, z, integ: Integrator = Integrator()):
    """The whole-stride residual (`condition_labels`) and the stride it came from.

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns (`unknown_labels`).
        integ: the integrator settings (`jax.jacfwd` needs its default `ForwardMode`).

    Returns:
        (residual, Stride): NaN wherever an integration failed.
    """
    if jnp.shape(z) != (problem.n_unknowns,):
        raise ValueError(
            f"{problem.model.name} {problem.kind}: z must have {problem.n_unknowns} entries "
            f"({', '.join(unknown_labels(problem))}), got shape {jnp.shape(z)}"
        )
    n = problem.model.n
    s = stride_pieces(problem, z, integ)
    ys = _swapped(problem, s.y_catch)
    match = jnp.concatenate([wrap(ys[:n] - s.y_back[:n]), ys[n:] - s.y_back[n:]])
    parts = [s.hand[:3], match]
    if problem.release is not None:
        rel = direction(s.x0) * s.y_release[0] - problem.release
        parts = [jnp.stack([rel])] + parts
    r = jnp.concatenate(parts)
    return jnp.where(s.ok, r, jnp.nan), s


def residual(problem: WholeStride, z, integ: Integrator = Integrator()) -> Float[Array, " c"]:
    """The whole-stride residual alone (`residual_and_stride`).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings.

    Returns:
        The residual (`condition_labels(problem)`), NaN where an integration failed.
    """
    return residual_and_stride(problem, z, integ)[0]


def mirror(problem: WholeStride, z) -> Float[Array, " k"]:
    """z_M, the unknowns of the mirrored, time-reversed stride (M: theta -> -theta, rates
    kept, time reversed): a root whenever z is one (with the release free).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.

    Returns:
        (-theta_2..n, dtheta_1..n, T_b, T_c) or (-theta_2..n, dtheta_1..n, T_b, T_f, T_p).
    """
    n = problem.model.n
    return jnp.concatenate([-z[: n - 1], z[n - 1 : 2 * n - 1], times(problem, z)[::-1]])


def symmetry_error(problem: WholeStride, z) -> Float[Array, ""]:
    """How far a root is from being symmetric: max |z_M - z| (angles mod 2 pi), i.e. the
    section state's angles (0 in Fix(M)) and the time asymmetry |T_b - T_c| (or T_p).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.

    Returns:
        The max-abs difference (rad and s; 0 for a symmetric stride).
    """
    n = problem.model.n
    d = jnp.concatenate([wrap(z[: n - 1]), times(problem, z)[::-1] - times(problem, z)])
    return jnp.max(jnp.abs(d)) if d.size else jnp.asarray(0.0)


def from_symmetric(problem: WholeStride, rates, t_first, t_section) -> np.ndarray:
    """The unknowns z of a symmetric gait (mid-swing rates, all angles 0 on the section).

    Arguments:
        problem: the whole-stride problem.
        rates: the gait's mid-swing rates (n, 1/s).
        t_first: continuous: the section (catch) time; ricochet: the release time (s).
        t_section: ricochet: the apex time (s); continuous: ignored (give t_first).

    Returns:
        z (continuous: T_c = T_b = t_first; ricochet: T_p = T_b = t_first, T_f twice the
        time from release to apex).
    """
    n = problem.model.n
    rates = np.asarray(rates, float)
    if problem.ricochet:
        ts = [t_first, 2.0 * (t_section - t_first), t_first]
    else:
        ts = [t_first, t_first]
    return np.concatenate([np.zeros(n - 1), rates, np.asarray(ts, float)])


def summary(problem: WholeStride, z, integ: Integrator = Integrator()) -> dict:
    """Host-side description of a stride at z: energy, period, stride length, theta_rel,
    symmetry error and the residual (floats, for tables and JSON).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings.

    Returns:
        A dict: "z", "residual_max", "energy" (J), "period" (s), "stride_length" (m),
        "release_deg" (ricochet; the root's s·θ1 at release), "symmetry_error",
        "section_state" (x0) and "times".
    """
    z = jnp.asarray(z, float)
    r, s = evaluate(problem, z, integ)
    out = {
        "z": np.asarray(z).tolist(),
        "residual_max": float(np.max(np.abs(np.asarray(r)))),
        "energy": float(problem.model.energy(s.x0)),
        "period": float(jnp.sum(times(problem, z))),
        "stride_length": float(s.hand[3]),
        "symmetry_error": float(symmetry_error(problem, z)),
        "section_state": np.asarray(s.x0).tolist(),
        "times": np.asarray(times(problem, z)).tolist(),
    }
    if problem.ricochet:
        out["release_deg"] = math.degrees(float(direction(s.x0) * s.y_release[0]))
    return out


@jit
def evaluate(problem: WholeStride, z, integ: Integrator = Integrator()):
    """`residual_and_stride`, compiled (one program per model structure and kind).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings.

    Returns:
        (residual, Stride).
    """
    return residual_and_stride(problem, z, integ)


@jit
def jacobian(problem: WholeStride, z, integ: Integrator = Integrator()) -> Float[Array, "c k"]:
    """The exact forward-mode Jacobian of the residual with respect to z (compiled).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings (default `ForwardMode` adjoint).

    Returns:
        J (n_conditions x n_unknowns).
    """
    return jax.jacfwd(lambda u: residual(problem, u, integ))(z)


def singular_values(problem: WholeStride, z, integ: Integrator = Integrator()) -> np.ndarray:
    """Singular values of the Jacobian at z, largest first (full column rank: the last is
    well above rounding; an implied equation shows as rows > rank).

    Arguments:
        problem: the whole-stride problem.
        z: the unknowns.
        integ: the integrator settings.

    Returns:
        The n_unknowns singular values (NumPy).
    """
    J = np.asarray(jacobian(problem, jnp.asarray(z, float), integ))
    return np.linalg.svd(J, compute_uv=False)


def parity_basis(problem: WholeStride) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases of the even (Q z = z) and odd (Q z = -z) unknowns, Q the linear
    involution z -> z_M (`mirror`).

    Arguments:
        problem: the whole-stride problem.

    Returns:
        (E (k x k_even), O (k x k_odd)): even: the rates, the palindromic time sums (and
        T_f); odd: the angles theta_2..n and the time differences.
    """
    k = problem.n_unknowns
    Q = np.asarray(jax.jacfwd(lambda z: mirror(problem, z))(jnp.zeros(k)))
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    return V[:, w > 0], V[:, w < 0]


def symmetry_blocks(problem: WholeStride, z, integ: Integrator = Integrator()) -> dict:
    """Singular values of the Jacobian on the even and the odd unknowns at a symmetric root
    (module docstring: ker J splits into even and odd parts there).  Even: the symmetric
    formulation's directions (a zero is the family tangent of the free-release ricochet);
    odd: the symmetry-breaking directions, whose smallest singular value measures how far
    the gait is from a symmetry-breaking bifurcation.

    Arguments:
        problem: the whole-stride problem.
        z: a symmetric root.
        integ: the integrator settings.

    Returns:
        {"even": singular values, "odd": singular values} (NumPy, largest first).
    """
    J = np.asarray(jacobian(problem, jnp.asarray(z, float), integ))
    E, O = parity_basis(problem)
    sv = lambda A: np.linalg.svd(A, compute_uv=False)  # noqa: E731
    return {"even": sv(J @ E), "odd": sv(J @ O)}
