"""Sensitivities of a gait to named model parameters, by the implicit function theorem.

At a converged gait the symmetry residual F(x, p) = 0 holds, with x the solved unknowns
(the free rates and, where it was solved, the release angle) and p the model's named
physical parameters (`jaxbrach params MODEL`).  Along the gait's continuation in p,

    dx/dp = -(dF/dx)^-1 dF/dp,

one LU of the square dF/dx for all the parameters at once (multiple right-hand sides).  The
period (2 t_section), the stride length (twice the shoulder's x at the section: the
section state is S o M symmetric about the vertical through the shoulder, so the next
handhold is its mirror image of the first, at the origin) and the energy (at the mid-swing
state) are functions q(x, p); their total derivatives are dq/dp = dq/dx dx/dp + dq/dp|_x.

One compiled program gives every partial: `jax.jacfwd` of (F, q) with respect to all the
rates, the release angle and all the named parameters (the elbow compliance only when asked
for: it compiles both elbow forms), so the program depends on the model's structure and
the gait, not on which names are asked for nor on the parameter values.

Held quantities are not unknowns: a rate held with `fix_rates` (and a ricochet release
angle held fixed, the default) has sensitivity 0 by definition -- the derivatives are those
of the gait with those values held.  Where dF/dx is singular (the gait is not locally unique
in the solved unknowns: a fold, or a family whose extra dimensions were not held) there is
no sensitivity, and `sensitivity` raises `ValueError` saying why.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.angles import check_point_release, warn_radians_in_degrees_slot
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.problem import ShootingProblem, unknowns_from_mask
from ..gait.shooting import initial_state, residual
from ..hybrid.phases import Integrator
from ..hybrid.results import RESULTS
from ..infra.jit import jit
from ..model.chain import Chain
from ..model.parameters import check_names
from ..solver.solution import Solution, unpack_solution
from .family import RANK_RTOL

QUANTITIES = ("period", "stride_length", "energy")
"""The gait quantities whose derivatives are reported, in the order of `_quantities`."""

RESIDUAL_TOL = 1e-8
"""A point is taken as a converged gait when max |residual| is at most this (SI)."""


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """Derivatives of a gait with respect to named parameters (per unit of the parameter,
    SI), row j for `names[j]`.

    Attributes:
        model: the model's name.
        gait: the gait's kind.
        names: the parameters, in the order asked for.
        parameters: their values at the gait.
        unknowns: the solved unknowns ("rate:I", "release"); every other rate (and a held
            release) has sensitivity 0.
        point: the gait (rates..., theta_rel in rad for ricochet).
        rates: (m, n) d rate_i / d p_j (1/s per unit).
        release: (m,) d theta_rel / d p_j in rad per unit (0 where held); None for
            continuous contact.
        period: (m,) total derivatives of the stride period (s per unit).
        stride_length: (m,) of the stride length (m per unit).
        energy: (m,) of the energy (J per unit).
        values: the period (s), stride length (m) and energy (J) at the gait.
        family_dimension: the local dimension of the gait's family (as in `solve`).
        condition: the condition number of dF/dx.
    """

    model: str
    gait: str
    names: tuple[str, ...]
    parameters: dict
    unknowns: tuple[str, ...]
    point: np.ndarray
    rates: np.ndarray
    release: np.ndarray | None
    period: np.ndarray
    stride_length: np.ndarray
    energy: np.ndarray
    values: dict
    family_dimension: int
    condition: float

    def __repr__(self) -> str:  # (the dataclass's prints every array)
        rows = []
        for j, name in enumerate(self.names):
            rates = ", ".join(f"{v:.4g}" for v in np.asarray(self.rates)[j])
            rows.append(
                f"  d/d {name}: rates [{rates}], period {float(self.period[j]):.4g}, stride "
                f"{float(self.stride_length[j]):.4g}, energy {float(self.energy[j]):.4g}"
            )
        return "\n".join(
            [f"Sensitivity: {self.model} {self.gait}, per unit of each parameter (SI):", *rows]
        )

    def of(self, name: str) -> dict:
        """One parameter's derivatives as plain data (docs/json.md, "solve": release in degrees per
        unit of the parameter, None for continuous contact)."""
        j = self.names.index(name)
        return {
            "rates": [float(v) for v in self.rates[j]],
            "release_deg": None if self.release is None else math.degrees(self.release[j]),
            "period": float(self.period[j]),
            "stride_length": float(self.stride_length[j]),
            "energy": float(self.energy[j]),
        }

    def to_dict(self) -> dict:
        """{NAME: {"rates", "release_deg", "period", "stride_length", "energy"}}: the
        `sensitivity` object of `solve --sensitivity`'s JSON."""
        return {name: self.of(name) for name in self.names}


def parse_names(names: str | Sequence[str]) -> tuple[str, ...]:
    """Parameter names from "A,B" or a sequence (blanks dropped).

    Raises:
        ValueError: no name, or a name given twice.
    """
    items = names.split(",") if isinstance(names, str) else list(names)
    out = tuple(str(n).strip() for n in items if str(n).strip())
    if not out:
        raise ValueError("no parameter names given for the sensitivity")
    dup = sorted({n for n in out if out.count(n) > 1})
    if dup:
        raise ValueError(f"parameter(s) {', '.join(dup)} given more than once")
    return out


def check_parameter_names(model: Chain, names: str | Sequence[str]) -> tuple[str, ...]:
    """The parsed names, checked against the model's (`jaxbrach params MODEL`).

    Raises:
        ValueError: an unknown name (listing the valid ones), none, or duplicates.
    """
    out = parse_names(names)
    check_names(model.structure, out, model.name)
    return out


def _quantities(model: Chain, gait: Gait, point, hs):
    """(period, stride length, energy) of the gait at `point` with half stride `hs`."""
    period = 2 * hs.t_section
    shoulder_x = model.shoulder(hs.y_section, gait.ricochet)[0][0]
    energy = model.energy(initial_state(model, point[: model.n]))
    return jnp.stack([period, 2 * shoulder_x, energy])


@jit
def _partials(problem: ShootingProblem, u, point, integ: Integrator):
    """(d(F, q)/du, (F, q), half-stride status) at the unknowns u: one forward-mode
    Jacobian of the residual F and the quantities q with respect to every unknown."""

    def f(v):
        model, p = problem.place(v, point)
        res, hs = residual(model, problem.gait, p, integ)
        out = jnp.concatenate([res, _quantities(model, problem.gait, p, hs)])
        return out, (out, hs.status)

    J, (val, status) = jax.jacfwd(f, has_aux=True)(u)
    return J, val, status


@jit
def _quantities_at(model: Chain, gait: Gait, point, integ: Integrator):
    res, hs = residual(model, gait, point, integ)
    return _quantities(model, gait, point, hs), res, hs.status


def gait_quantities(
    model: Chain, gait: Gait, point, integrator: Integrator = Integrator()
) -> dict[str, float]:
    """The period (s), stride length (m) and energy (J) of the gait at `point` (rates...,
    theta_rel in rad for ricochet), from its half stride (no stride simulation)."""
    anon = model.anonymous().with_known_compliance()
    q, _, _ = _quantities_at(anon, gait, jnp.asarray(point, float), integrator)
    return dict(zip(QUANTITIES, (float(v) for v in np.asarray(q))))


def _point(model: Chain, gait: Gait, solution, release_deg) -> np.ndarray:
    """The gait's point from a `Solution` (converged) or rates (+ release_deg), or a full
    point (rates..., theta_rel in rad)."""
    if isinstance(solution, Solution):
        if not bool(solution.converged):
            raise ValueError(f"the solution did not converge ({solution.message}): no sensitivity")
        return unpack_solution(solution, model, gait)[2]  # (another model's: refused by name)
    p = np.asarray(solution, float).ravel()
    n = model.n
    if gait.ricochet and p.size == n:
        if release_deg is None:
            raise ValueError("the ricochet gait needs its release angle (release_deg)")
        warn_radians_in_degrees_slot(release_deg, "release_deg", stacklevel=4)
        p = np.append(p, math.radians(release_deg))
    elif release_deg is not None:
        raise ValueError("release_deg is for ricochet rates without a release angle")
    if p.size != gait.n_params(model) or not np.all(np.isfinite(p)):
        raise ValueError(
            f"{model.name} {gait.kind}: expected {gait.n_params(model)} finite values "
            f"(rates{', theta_rel in rad' if gait.ricochet else ''}), got {p.tolist()}"
        )
    check_point_release(p, n, gait, "solution")
    return p


def _free_mask(model: Chain, gait: Gait, fix_rates, free_release: bool) -> tuple[bool, ...]:
    for i in fix_rates:
        if not 0 <= i < model.n:
            raise ValueError(f"rate index {i + 1} out of range 1..{model.n}")
    if free_release and not gait.ricochet:
        raise ValueError("free_release applies to the ricochet gait only")
    free = [i not in fix_rates for i in range(model.n)]
    return tuple(free + ([bool(free_release)] if gait.ricochet else []))


def _singular_reason(model, gait, unknowns, sv, family_dim) -> str:
    cond = sv[0] / sv[-1] if sv.size and sv[-1] > 0 else math.inf
    solved = ", ".join(u.replace("rate:", "rate ") for u in unknowns)
    why = (
        f"the gaits form a {family_dim}-parameter family here: hold {family_dim} more "
        "(fix_rates / --fix-rate, or the release)"
        if family_dim > 0
        else "the gait is not locally unique in them (a fold or a branch point)"
    )
    return (
        f"{model.name} {gait.kind}: the Jacobian of the conditions with respect to the solved "
        f"unknowns ({solved}) is singular (condition number {cond:.1e}): {why}; "
        "no sensitivity"
    )


def _rank(J: np.ndarray) -> int:
    if J.size == 0:
        return 0
    sv = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(sv > RANK_RTOL * sv[0])) if sv[0] > 0 else 0


def sensitivity(
    model: Chain,
    gait: Gait | str,
    solution,
    names: str | Sequence[str],
    *,
    release_deg: float | None = None,
    fix_rates: Sequence[int] = (),
    free_release: bool = False,
    integrator: Integrator = Integrator(),
) -> Sensitivity:
    """Derivatives of a converged gait's rates, release angle, period, stride length and
    energy with respect to named model parameters (implicit function theorem).

    Arguments:
        model: the model (as for `solve`).
        gait: the gait.
        solution: a converged `Solution`, or the gait's rates (with `release_deg` for
            ricochet), or its full point (rates..., theta_rel in rad).
        names: parameter names (`jaxbrach params MODEL`), a sequence or "A,B".
        release_deg: the release angle (degrees) when `solution` is the rates of a
            ricochet gait.
        fix_rates: 0-based indices of the rates held when the gait was solved (as for
            `solve`): held rates have sensitivity 0.
        free_release: whether the release angle was solved for (else it was held, and
            has sensitivity 0).
        integrator: the integration settings (those of the solve).

    Returns:
        A `Sensitivity`.

    Raises:
        ValueError: an unknown name (listing the valid ones), a point that is not a
            converged gait, a non-square system, or a singular dF/dx (saying why).
    """
    model, gait = as_model(model), as_gait(gait)
    names = check_parameter_names(model, names)
    point = _point(model, gait, solution, release_deg)
    free = _free_mask(model, gait, tuple(fix_rates), free_release)
    anon = model.anonymous()
    solved = unknowns_from_mask(anon, gait, free)
    ShootingProblem(anon, gait, solved).check_square()
    variables = unknowns_from_mask(anon, gait, [True] * len(free))
    comp = anon.structure.compliance_param
    params = tuple(n for n in anon.structure.names() if n != comp or n in names)
    problem = ShootingProblem(anon.with_known_compliance(params), gait, variables + params)
    J, val, status = _partials(
        problem, problem.pack(jnp.asarray(point)), jnp.asarray(point), integrator
    )
    J, val = np.asarray(J), np.asarray(val)
    c, nv = problem.n_conditions, len(variables)
    rmax = float(np.max(np.abs(val[:c]))) if c else 0.0
    if status != RESULTS.successful or not rmax <= RESIDUAL_TOL:
        why = RESULTS[status] if status != RESULTS.successful else f"residual {rmax:.2e}"
        raise ValueError(f"{model.name} {gait.kind}: not a converged gait ({why}): no sensitivity")
    ix = [variables.index(u) for u in solved]
    ip = [nv + params.index(n) for n in names]
    family_dim = nv - _rank(J[:c, :nv])
    dx, cond = _implicit(model, gait, solved, J[:c, ix], J[:c, ip], family_dim)
    dvars = np.zeros((nv, len(names)))
    dvars[ix] = dx
    dq = J[c:, :nv] @ dvars + J[c:, ip]  # total derivatives of the quantities
    n = model.n
    return Sensitivity(
        model=model.name,
        gait=gait.kind,
        names=names,
        parameters={k: float(model.params[k]) for k in names},
        unknowns=solved,
        point=point,
        rates=dvars[:n].T.copy(),
        release=dvars[n].copy() if gait.ricochet else None,
        period=dq[0],
        stride_length=dq[1],
        energy=dq[2],
        values=dict(zip(QUANTITIES, (float(v) for v in val[c:]))),
        family_dimension=family_dim,
        condition=cond,
    )


def _implicit(model, gait, solved, Jx: np.ndarray, Jp: np.ndarray, family_dim: int):
    """(dx/dp = -Jx^-1 Jp, condition number of Jx): one LU, all parameters at once.

    Raises:
        ValueError: Jx singular (rank below its size at `RANK_RTOL`) or not finite.
    """
    if Jx.shape[0] == 0:
        return np.zeros((0, Jp.shape[1])), 1.0
    if not (np.all(np.isfinite(Jx)) and np.all(np.isfinite(Jp))):
        raise ValueError(f"{model.name} {gait.kind}: the Jacobian is not finite: no sensitivity")
    sv = np.linalg.svd(Jx, compute_uv=False)
    if not sv[-1] > RANK_RTOL * sv[0]:
        raise ValueError(_singular_reason(model, gait, solved, sv, family_dim))
    return -np.linalg.solve(Jx, Jp), float(sv[0] / sv[-1])


__all__ = [
    "QUANTITIES",
    "Sensitivity",
    "check_parameter_names",
    "gait_quantities",
    "parse_names",
    "sensitivity",
]
