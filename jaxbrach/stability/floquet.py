"""Floquet multipliers of a gait's stride map, where that map is smooth.

Massless arms (point mass, rigid body; docs/physics.md, "Massless arms"): every catch of a
perturbed motion stays collisionless, so the stride map (`stride_map`) is smooth and
conserves energy, and `jax.jacfwd` through it (events included) is exact.

The reduced map.  The stride map runs from the section Sigma = {theta_1 = 0} to itself.
Its full-state (2n) Jacobian has two trivial multipliers: 0, the time shift (a start moved
along the orbit ends at the same section crossing), and 1, the energy (the tangent of the
gait's family; simple here, measured to ~1e-10 -- the Jordan block at 1 belongs to the
fixed-time monodromy, not to this section-to-section map).  Rather than pick them out, the
map is reduced to Sigma and the gait's energy level E, in the coordinates

    z = (theta_2..theta_n, p_2..p_n),   p = M(theta) dtheta  (the pinned chain's momenta).

`lift` solves H(theta, p) = E for p_1 (a quadratic; the root whose dtheta_1 has the gait's
sign), the stride map maps the state, `section_coordinates` projects back.  With
theta_1 = 0 on Sigma the induced 2-form is sum_{i>=2} dtheta_i ^ dp_i, the standard
Omega = [[0, I], [-I, 0]] in z.  J (2n-2 square) is `jax.jacfwd` of that composite (one
compiled program per model structure) and is checked against central differences of
simulated strides (`fd_jacobian`).

What the rules give (measured, tests/test_stability.py):
- Continuous contact: det J = 1 and reciprocal pairs, to ~1e-10; J R J R = I with the
  reversor R = diag(-I, I) (mirror + time reversal), since the rest rule (catch at
  dtheta_1 = 0) is its own time reverse.  The catch places the new hold as a function of
  the state, which changes the form by dPx ^ dh (Px: the body's horizontal momentum at the
  catch, h: the new hold's x); this vanishes at the symmetric catch (theta_2 = 0), so J is
  symplectic at the gait without the map being symplectic everywhere.
- Ricochet: det J != 1 (0.936 for the rigid body at theta_rel = 40 deg, dtheta_1 = 9): the
  map is neither symplectic nor reversible.  det J = 1 + {Px, h}_z exactly (the bracket
  of the flight's horizontal momentum and the new hold's position in z), and the release
  rule (theta_1 = theta_rel) is not the time reverse of the catch rule (the arm along the
  velocity normal).  Energy is still conserved; multipliers need not pair.

Classification (`multiplier_kind`, tolerance `tol`, default 1e-6, raised to 100 x the AD/FD
disagreement when that is measured: a simple multiplier is known to about that error):
all |mu| = 1 within tol -> "elliptic", or "parabolic" when one lies within sqrt(tol) of
+-1 (a double multiplier there: its error is ~sqrt(error of J)); any |mu| off the circle
-> "hyperbolic".  `stability` says what that means here: "neutral" (elliptic),
"marginal" (parabolic), "unstable" (some |mu| > 1) or "asymptotically stable" (all
|mu| < 1: possible only where the map is not symplectic).

Krein signature of an elliptic multiplier mu (v its eigenvector):
kappa = sign Im(conj(v)^T Omega v).  For the oscillator q' = p, p' = -q (positive energy)
the flow's multiplier e^{+i t} has kappa = +1, its conjugate -1: the member of each pair
with kappa = +1 turns in the direction of the positive-energy flow.  Defined only where J
is symplectic (else None).

The point mass (n = 1): z is empty -- on Sigma and the level E the gait is the only state
-- so the reduced map is 0-dimensional: no multipliers, vacuously "elliptic" (a perturbed
start is a neighbouring gait of the family), det 1 by convention.

Massive hands (two-, three-, five-link): the gaits' catch is tangential (zero hand speed
at the top of the hand's path); a perturbed hand crosses the ceiling with a speed
~ sqrt(perturbation) or misses it, so the map is not differentiable at the gait and no
multipliers are given: `smooth` False, the `reason`, and the measured catch-speed exponent
(`catch_speed_fit`; perturbed motion: `jaxbrach simulate --perturb`).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.angles import release_in_radians
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..hybrid.phases import Integrator
from ..infra.arrays import host_array
from ..infra.jit import jit
from ..model.chain import Chain
from ..solver.solution import Solution, unpack_solution
from ..stride.catch_speed import catch_speed_fit
from ..stride.map import STATUS_NAMES, STATUS_OK, StrideSettings, stride, stride_map
from ..stride.simulation import PERIODIC_TOL, NotAGait, check_gait
from .multipliers import (
    krein_signs,
    multiplier_kind,
    omega,
    reciprocity_error,
    reversibility_error,
    trivial_multipliers,
)

DEFAULT_TOL = 1e-6
FD_STEP = 1e-5  # central differences in z (rad, kg m^2/s): error ~1e-10 for the rigid body
NOT_SMOOTH = (
    "massive hands: the gait's catch is tangential (the swing hand reaches the ceiling with "
    "zero velocity at the top of its path), so a perturbed hand crosses the ceiling with a "
    "speed ~ sqrt(perturbation) and a plastic catch, or misses it: the stride map is not "
    "differentiable at the gait and has no Floquet multipliers. Simulate perturbed strides "
    "instead: `jaxbrach simulate FILE --perturb energy=+1e-4`."
)


# --- the reduced coordinates -----------------------------------------------------------


def section_coordinates(model: Chain, y):
    """z = (theta_2..theta_n, p_2..p_n) of a pinned state y = (theta, dtheta) on Sigma."""
    n = model.n
    p = model.mass_matrix(y[:n]) @ y[n:]
    return jnp.concatenate([y[1:n], p[1:]])


def lift(model: Chain, z, energy, sign):
    """The pinned state on Sigma (theta_1 = 0) with coordinates z and energy `energy`:
    p_1 from H = 1/2 p^T M^-1 p + V = E, the root with sign(dtheta_1) = `sign` (NaN where
    the level has no such state)."""
    n = model.n
    theta = jnp.concatenate([jnp.zeros(1), z[: n - 1]])
    W = jnp.linalg.inv(model.mass_matrix(theta))
    pot = model.energy(jnp.concatenate([theta, jnp.zeros(n)]))
    pr = z[n - 1 :]
    a, b = W[0, 0], W[0, 1:] @ pr
    c = pr @ W[1:, 1:] @ pr + 2.0 * (pot - energy)
    rate1 = sign * jnp.sqrt(b * b - a * c)  # dtheta_1 = W[0] @ p = a p_1 + b
    p = jnp.concatenate([((rate1 - b) / a)[None], pr])
    return jnp.concatenate([theta, W @ p])


_lift = jit(lift)  # host calls: one small program instead of op-by-op dispatch
_section_coordinates = jit(section_coordinates)
_energy = jit(lambda model, y: model.energy(y))


@jit(store="floquet-jacobian")  # a later process (`jaxbrach stability`) loads it compiled
def _linearize(model, z0, energy, sign, ricochet, release, settings, integ):
    """(J reduced, J full, the gait's StrideResult) at z0: jacfwd through the stride (events
    included), lift and projection by the chain rule; one program per model structure.

    Traced as one program rather than as `jax.jacfwd` of the compiled `stride_map` at top
    level: that transformed the stride's whole jaxpr eagerly (jvp, then vmap, ~25 s of
    every `jaxbrach stability` process, warm cache or not), and a program can be stored."""
    y0 = lift(model, z0, energy, sign)

    def full(y):
        r = stride(model, y, jnp.zeros((), jnp.float64), ricochet, release, settings, integ)
        return r.y, r

    J_full, r = jax.jacfwd(full, has_aux=True)(y0)
    d_lift = jax.jacfwd(lambda z: lift(model, z, energy, sign))(z0)
    d_proj = jax.jacfwd(lambda y: section_coordinates(model, y))(r.y)
    return d_proj @ J_full @ d_lift, J_full, r


@dataclasses.dataclass(frozen=True)
class GaitMap:
    """A gait's stride map in reduced coordinates.

    model: the chain (compiled anonymous); ricochet, release: the gait's rule (release in
    rad, 0 for continuous); energy (J) and sign (of dtheta_1) define the level and the
    lift; z0: the gait's start in z; y0: its start state."""

    model: Chain
    ricochet: bool
    release: float
    energy: float
    sign: float
    z0: np.ndarray
    y0: np.ndarray

    @classmethod
    def of(cls, model: Chain, gait: Gait, rates, release: float | None = None) -> GaitMap:
        """Raises ValueError for wrong rates, a zero theta_1 rate or a missing release."""
        rates = np.asarray(rates, float)
        if rates.shape != (model.n,) or not np.all(np.isfinite(rates)):
            raise ValueError(f"{model.name} needs {model.n} finite rates, got {rates.tolist()}")
        if rates[0] == 0.0:
            raise ValueError("the theta_1 rate at mid-swing is 0: no direction of travel")
        if gait.ricochet and release is None:
            raise ValueError("a ricochet gait needs its release angle in (0, pi) rad")
        if gait.ricochet:
            release_in_radians(release, "release")  # says so where it looks like degrees
        anon = model.anonymous().with_known_compliance()
        y0 = np.concatenate([np.zeros(model.n), rates])  # `initial_state`
        z0 = np.asarray(_section_coordinates(anon, jnp.asarray(y0)))
        return cls(
            anon,
            bool(gait.ricochet),
            float(release) if gait.ricochet else 0.0,
            float(_energy(anon, jnp.asarray(y0))),
            float(np.sign(rates[0])),
            z0,
            y0,
        )

    def _args(self):
        return (
            host_array(self.energy),
            host_array(self.sign),
            host_array(self.ricochet, bool),
            host_array(self.release),
        )

    def linearize(self, settings=None, integ=None):
        """(J reduced, J full, the gait's stride as numpy) from jax.jacfwd."""
        energy, sign, ric, rel = self._args()
        settings = settings if settings is not None else StrideSettings()
        integ = integ if integ is not None else Integrator()
        J, J_full, r = _linearize(
            self.model, host_array(self.z0), energy, sign, ric, rel, settings, integ
        )
        return np.asarray(J), np.asarray(J_full), jax.tree_util.tree_map(np.asarray, r)

    def step(self, z, settings=None, integ=None) -> np.ndarray:
        """The reduced stride map at z, by a simulated stride (the compiled `stride_map`).

        Raises RuntimeError if the stride failed, fell or did not catch."""
        energy, sign, _, _ = self._args()
        y = _lift(self.model, jnp.asarray(z, jnp.float64), energy, sign)
        r = stride_map(
            self.model,
            y,
            ricochet=self.ricochet,
            release=self.release,
            settings=settings,
            integ=integ,
        )
        _check_stride(r)
        return np.asarray(_section_coordinates(self.model, r.y))


def _check_stride(r) -> None:
    status = int(r.status)
    if status != STATUS_OK or bool(r.fell) or not bool(r.caught):
        what = STATUS_NAMES[status] if status != STATUS_OK else ("fell" if r.fell else "no catch")
        raise RuntimeError(f"the stride did not complete ({what})")


def fd_jacobian(gm: GaitMap, h: float = FD_STEP) -> np.ndarray:
    """Central differences of the reduced map (2 (2n - 2) simulated strides)."""
    cols = [(gm.step(gm.z0 + h * e) - gm.step(gm.z0 - h * e)) / (2 * h) for e in np.eye(gm.z0.size)]
    return np.stack(cols, axis=1) if cols else np.zeros((0, 0))


# --- the result --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Floquet:
    """Floquet multipliers of a gait's stride map (or why there are none).

    Attributes:
        model: the model's name.
        gait: the gait's kind.
        smooth: whether the map is differentiable at the gait (massless arms).
        energy: the gait's energy (J).
        multipliers: the reduced map's (complex, 2n - 2; sorted by angle) when smooth.
        kind: "elliptic", "parabolic" or "hyperbolic" (`multiplier_kind`).
        stability: "neutral", "marginal", "unstable" or "asymptotically stable".
        krein: per multiplier, +1/-1 for an elliptic one where J is symplectic, else 0
            (None where J is not symplectic).
        jacobian: J, the reduced map's Jacobian (2n - 2 square).
        det: det J.
        symplectic_error: max |J^T Omega J - Omega|.
        reciprocity_error: how far the multipliers are from pairing as mu, 1/mu
            (`reciprocity_error`).
        reversibility_error: how far J is from reversible (`reversibility_error`).
        fd_error: max |J - J_fd| against central differences (None if not measured).
        tol: the classification tolerance used.
        trivial: how the trivial multipliers were removed (`trivial_multipliers`).
        periodicity_error: the gait's stride: the distance of its end from its start.
        reason: why there are no multipliers, for a map that is not smooth.
        catch_speed_fit: then, the measured catch speed against perturbation
            (`catch_speed_fit`).
        note: anything else worth knowing (the point mass's empty reduced map).
    """

    model: str
    gait: str
    smooth: bool
    energy: float
    multipliers: np.ndarray | None = None
    kind: str | None = None
    stability: str | None = None
    krein: list | None = None
    jacobian: np.ndarray | None = None
    det: float | None = None
    symplectic_error: float | None = None
    reciprocity_error: float | None = None
    reversibility_error: float | None = None
    fd_error: float | None = None
    tol: float | None = None
    trivial: dict | None = None
    periodicity_error: float | None = None
    reason: str | None = None
    catch_speed_fit: dict | None = None
    note: str | None = None

    def __repr__(self) -> str:  # (the dataclass's prints J and every field)
        head = f"Floquet: {self.model} {self.gait}"
        if not self.smooth:
            return f"{head}: not smooth ({self.reason})"
        mus = ", ".join(f"{complex(m):.6g}" for m in np.asarray(self.multipliers))
        return f"{head}: {self.kind}, {self.stability}; multipliers [{mus}]"

    @property
    def max_abs(self) -> float | None:
        """Largest |mu| (1 for an empty reduced map: only the trivial multipliers)."""
        if self.multipliers is None:
            return None
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else 1.0

    @property
    def symplectic(self) -> bool | None:
        return None if self.symplectic_error is None else self.symplectic_error <= self.tol

    @property
    def catch_speed_exponent(self) -> float | None:
        return None if self.catch_speed_fit is None else self.catch_speed_fit["exponent"]

    def to_dict(self) -> dict:
        """JSON-ready (the keys of docs/json.md, "stability", first)."""
        mu = self.multipliers
        out = {
            "smooth": self.smooth,
            "multipliers": None if mu is None else [[float(m.real), float(m.imag)] for m in mu],
            "max_abs": self.max_abs,
            "kind": self.kind,
            "trivial": self.trivial,
        }
        if not self.smooth:
            out |= {"reason": self.reason, "catch_speed_exponent": self.catch_speed_exponent}
        names = ("stability", "krein", "det", "symplectic_error", "reciprocity_error")
        names += ("reversibility_error", "fd_error", "tol", "periodicity_error", "energy")
        out |= {k: getattr(self, k) for k in names}
        out["symplectic"] = self.symplectic
        out["jacobian"] = None if self.jacobian is None else self.jacobian.tolist()
        out["abs"] = None if mu is None else [float(abs(m)) for m in mu]
        out["arg_deg"] = None if mu is None else [math.degrees(np.angle(m)) for m in mu]
        out |= {"catch_speed_fit": self.catch_speed_fit, "note": self.note}
        return out


POINT_MASS_NOTE = (
    "n = 1: on the section theta_1 = 0 and the energy level the gait is the only state, so "
    "the reduced map is 0-dimensional: no multipliers besides the trivial ones (vacuously "
    "elliptic: a perturbed start is a neighbouring gait of the family)"
)


def _from_jacobian(base: dict, J, J_full, r, fd_error, tol) -> Floquet:
    if fd_error is not None:
        tol = max(tol, 100.0 * fd_error)
    om = omega(J.shape[0] // 2)
    sym_err = float(np.max(np.abs(J.T @ om @ J - om)))
    mu, krein = krein_signs(J, tol)
    order = sorted(range(mu.size), key=lambda k: (round(float(np.angle(mu[k])), 12), abs(mu[k])))
    mu, krein = mu[order], [krein[k] for k in order]
    kind, stability = multiplier_kind(mu, tol)
    return Floquet(
        **base,
        smooth=True,
        multipliers=mu,
        kind=kind,
        stability=stability,
        krein=krein if sym_err <= tol else None,
        jacobian=J,
        det=float(np.linalg.det(J)),
        symplectic_error=sym_err,
        reciprocity_error=reciprocity_error(mu),
        reversibility_error=reversibility_error(J),
        fd_error=fd_error,
        tol=tol,
        trivial=trivial_multipliers(J_full, mu),
        periodicity_error=float(r.periodicity_error),
    )


def _gait_args(model, gait, rates, release):
    """(model, gait, rates, release) of `floquet`'s two forms (its docstring)."""
    if isinstance(model, Solution) or isinstance(rates, Solution):
        own = isinstance(model, Solution)
        sol = model if own else rates
        if own and (gait is not None or rates is not None) or release is not None:
            raise TypeError("floquet(sol): a Solution brings its gait; pass nothing else of it")
        m, g, p = unpack_solution(
            sol, None if own else as_model(model), None if gait is None else as_gait(gait)
        )
        return m, g, p[: m.n], float(p[m.n]) if g.ricochet else None
    if gait is None or rates is None:
        raise TypeError("floquet takes (model, gait, rates[, release]) or a Solution: floquet(sol)")
    return as_model(model), as_gait(gait), rates, release


def floquet(
    model,
    gait: Gait | str | None = None,
    rates=None,
    release: float | None = None,
    *,
    fd: bool = True,
    tol: float = DEFAULT_TOL,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
) -> Floquet:
    """Floquet multipliers of the symmetric gait with mid-swing `rates` (1/s) and, for a
    ricochet gait, release angle `release` (rad), on the whole-stride map:
    `floquet(model, gait, rates, release)`, or `floquet(sol)` of a `Solution` from
    `jaxbrach.solve` (its model, gait, rates and release).

    Massless arms: the reduced map's multipliers (module docstring), `fd` also measuring
    the finite-difference Jacobian (2 (2n - 2) strides).  Massive hands: `smooth` False,
    `reason` and the catch-speed fit (`catch_speed_fit`).

    Arguments:
        model: the model (or a `Solution`: then nothing else of the gait is given).
        gait: the gait (or its kind).
        rates: the gait's mid-swing rates (1/s), or a `Solution` of this model and gait.
        release: its release angle (rad), for ricochet.
        fd: also measure the Jacobian by central differences (`Floquet.fd_error`).
        tol: the classification tolerance (raised to 100 x the AD/FD disagreement).
        settings: the stride map's catch tolerance and phase time limit.
        integ: the integration settings.

    Returns:
        A `Floquet`: `multipliers`, `kind` and `stability` where the map is smooth, else
        `smooth` False with the `reason` and `catch_speed_fit`.

    Raises:
        TypeError: a gait neither given nor in a Solution, or a Solution with rates.
        ValueError: bad rates or release; another model's or gait's Solution.
        NotAGait: a start that is not a gait (a ValueError and a RuntimeError): the stride
            map does not bring it back (massless arms: periodicity error > 1e-7, e.g. a
            later section crossing; massive hands: > 1e-6).
        RuntimeError: a stride that does not complete.
    """
    model, gait, rates, release = _gait_args(model, gait, rates, release)
    gm = GaitMap.of(model, gait, rates, release)
    base = {"model": model.name, "gait": gait.kind, "energy": gm.energy}
    if model.has_swing_arm:  # the catch-speed fit perturbs the gait: first, is it one?
        check_gait(model, gait, rates, release)
        fit = catch_speed_fit(model, gait, rates, release, integ=integ)
        return Floquet(**base, smooth=False, reason=NOT_SMOOTH, catch_speed_fit=fit)
    if model.n == 1:
        return Floquet(
            **base,
            smooth=True,
            multipliers=np.zeros(0, complex),
            kind="elliptic",
            stability="neutral",
            krein=[],
            jacobian=np.zeros((0, 0)),
            det=1.0,
            symplectic_error=0.0,
            reciprocity_error=0.0,
            reversibility_error=0.0,
            tol=tol,
            trivial={
                "method": "none needed: the reduced map is 0-dimensional",
                "removed": ["time shift (the section)", "energy (the level E)"],
            },
            note=POINT_MASS_NOTE,
        )
    J, J_full, r = gm.linearize(settings, integ)
    _check_stride(r)
    if not float(r.periodicity_error) <= PERIODIC_TOL:
        raise NotAGait(
            f"the stride map does not bring this start back (periodicity error "
            f"{float(r.periodicity_error):.2e} > {PERIODIC_TOL:g}): not a gait of the map "
            "(its catch is the first rest of the arm, its section the next theta_1 = 0)",
            float(r.periodicity_error),
        )
    fd_error = None
    if fd:
        fd_error = float(np.max(np.abs(J - fd_jacobian(gm)))) if J.size else 0.0
    return _from_jacobian(base, J, J_full, r, fd_error, tol)
