"""One generic planar chain for every brachiation model.

The chain has a support arm (links numbered from the support hand to the
shoulder), a swing arm (shoulder to swing hand, the mirror copy of the support
arm), an optional torso hinged at the shoulder and an optional point mass at
the shoulder.  Every link angle is absolute, from the downward vertical,
counter-clockwise positive; a link at angle theta points along
u(theta) = (sin theta, -cos theta).

Links that are never a degree of freedom (a massless swing arm, which the
massless-arm models swing into place for free) are left out of the state.
The state of the pinned swing is (theta, dtheta) with the support hand fixed at
the origin on the ceiling (y = 0); the state of the free flight is
(x, y, theta, dx, dy, dtheta) with (x, y) the shoulder.  In flight, a link
whose motion moves no mass (a massless support arm) is not a degree of
freedom either: its angle is frozen and its rate is zero.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..infra.arrays import host_array
from . import compliance as _compliance
from . import derived as _derived
from .compliance import COMPLIANCE_DIRECT_MIN
from .linalg import solve_mass
from .linalg import solve_spd as solve_spd  # re-exported (tests import it from here)
from .parameters import G as G  # re-exported (m/s^2)
from .parameters import (
    Structure,
    check_names,
    compliance_reference,
    state_arrays,
    structure_from_links,
    validate,
)
from .segments import Link


class Chain(eqx.Module):
    """A planar brachiating chain: a static structure and named physical parameters.

    Build one with `Chain.build` (or a builder such as `jaxbrach.five_link()`); read its
    parameters with `chain.parameters()` and replace them by name with `chain.replace(...)`
    (`jaxbrach.model.parameters` describes the names).  Derived (properties, one entry per
    *state* link in the link order of docs/physics.md): `lengths`, `masses`, `coms` (from the link's
    shoulder-side end), `inertias`; and `shoulder_mass`, `arm_reach` (one whole arm), `g`.

    Attributes:
        name: the model's name ("five-link"); static, like every field but `params`.
        link_names: the state's links in order (docs/physics.md, "Coordinates").
        joint_names: the arm's joints from the shoulder outward, the hand last.
        n_arm: links per arm.
        has_swing_arm: whether the swing arm is in the state (not for massless arms).
        has_torso: whether the chain has a torso (the state's last link).
        flight_dof: per state link, whether it is a degree of freedom in flight.
        structure: which parts exist (`Structure`).
        params: {NAME: 0-d array}, one entry per physical part (an arm part is used by both
            arms); arrays, so they can be traced and differentiated.
        derived: the parameter-derived arrays, set by `materialized()` only (else None).
        elbow_form: "cond" (a `lax.cond` on the compliance, both forms compiled),
            "direct" or "schur" (`compliance`); derived, never saved: `with_known_compliance`.
    """

    name: str = eqx.field(static=True)
    link_names: tuple[str, ...] = eqx.field(static=True)
    joint_names: tuple[str, ...] = eqx.field(static=True)
    n_arm: int = eqx.field(static=True)
    has_swing_arm: bool = eqx.field(static=True)
    has_torso: bool = eqx.field(static=True)
    flight_dof: tuple[bool, ...] = eqx.field(static=True)
    structure: Structure = eqx.field(static=True)
    params: dict[str, Float[Array, ""]]
    derived: _derived.Derived | None = None  # set by `materialized()` only (see there)
    elbow_form: str = eqx.field(static=True, default="cond")

    def __check_init__(self):
        _compliance.check_form(self)

    # ------------------------------------------------------------------ build
    @classmethod
    def build(
        cls,
        name: str,
        arm: Sequence[Link],
        torso: Link | None = None,
        shoulder_mass: float = 0.0,
        joint_names: Sequence[str] | None = None,
        g: float = G,
        *,
        part_names: Sequence[str] | None = None,
        torso_part: str | None = None,
        shoulder_param: str = "shoulder.mass",
        shoulder_in_arms: bool = False,
        compliant_joint: int | None = None,
        compliance: float = 1.0,
    ) -> Chain:
        """Build a chain from one arm (links listed from the shoulder outward), an optional
        torso hinged at the shoulder and an optional shoulder point mass.

        Both arms use the same arm parts (the hand-swap symmetry needs them equal).  A
        massless link is a massless part (a distance constraint, only a length); if every
        arm link is massless the swing arm is not a degree of freedom and is left out of the
        state (it is placed for free at the catch).

        Arguments:
            part_names: parameter names of the arm parts (default: the link names, spaces
                as underscores); torso_part likewise (default: the torso link's name).
            shoulder_param: the name of the shoulder mass parameter (if shoulder_mass > 0).
            shoulder_in_arms: the two-link convention (see `parameters.Structure`).
            compliant_joint: index of the arm joint (between arm links a and a + 1) given a
                relative-rotation inertia, named `<joint name>.compliance`, value
                `compliance` (1 = free pin joint, 0 = locked).

        Raises:
            ValueError: for an empty arm, a chain with no mass, a link whose motion moves no
                mass in the pinned swing, or invalid values.
        """
        structure, values, joint_names = structure_from_links(
            arm,
            torso,
            shoulder_mass,
            joint_names,
            g,
            part_names=part_names,
            torso_part=torso_part,
            shoulder_param=shoulder_param,
            shoulder_in_arms=shoulder_in_arms,
            compliant_joint=compliant_joint,
            compliance=compliance,
        )
        return cls.from_structure(name, structure, values, joint_names)

    @classmethod
    def from_structure(
        cls, name: str, structure: Structure, values: dict, joint_names: Sequence[str]
    ) -> Chain:
        """A chain from its structure and parameter values (checked when concrete)."""
        check_names(structure, values, name)
        missing = [n for n in structure.names() if n not in values]
        if missing:
            raise ValueError(f"{name}: missing parameter(s) {', '.join(missing)}")
        validate(structure, values)
        return cls(
            name=name,
            link_names=structure.link_names(),
            joint_names=tuple(joint_names),
            n_arm=len(structure.arm_labels),
            has_swing_arm=structure.has_swing_arm,
            has_torso=structure.torso_part is not None,
            flight_dof=structure.flight_dof(),
            structure=structure,
            params={k: host_array(values[k]) for k in structure.names()},  # infra.arrays
        )

    def __hash__(self):
        # equinox hashes the static part of a module it is handed as a function (e.g.
        # `eqx.filter_jit(problem.residual)`), where `params` is a dict of None leaves: hash
        # its items (a dict itself is unhashable).
        items = tuple(self.params.items())
        return hash((type(self), self.name, self.structure, items, self.elbow_form))

    # ------------------------------------------------------------- parameters
    def parameters(self) -> dict[str, float]:
        """The named physical parameters as floats (docs/json.md, "params"; display order)."""
        return {k: float(self.params[k]) for k in self.structure.names()}

    def replace(self, values: dict | None = None, /, **named) -> Chain:
        """This chain with some parameters replaced by name, e.g.
        `chain.replace({"torso.com": 0.0})`.  Values may be traced arrays (then they are
        not range-checked); concrete ones are checked.  A chain not in the "cond" elbow
        form gets the form of its new compliance (`with_known_compliance`).

        Raises:
            ValueError: an unknown name (listing the valid ones) or an invalid value.
        """
        values = {**(values or {}), **named}
        check_names(self.structure, values, self.name)
        new = {**self.params, **{k: host_array(v) for k, v in values.items()}}
        validate(self.structure, {**self.params, **values})
        form = self.elbow_form
        form = form if form == "cond" else _compliance.known_form(self.structure, new)
        return dataclasses.replace(self, params=new, derived=None, elbow_form=form)

    def with_elbow_form(self, form: str) -> Chain:
        """This chain with its elbows solved in `form` (`elbow_form`; checked)."""
        return self if form == self.elbow_form else dataclasses.replace(self, elbow_form=form)

    def with_known_compliance(self, unknowns=()) -> Chain:
        """This chain with the one elbow form a held, concrete compliance needs ("direct" for
        c >= COMPLIANCE_DIRECT_MIN, else "schur"); "cond" where it is traced or among
        `unknowns`.  On the host, before tracing: one form compiled, the same digits."""
        return self.with_elbow_form(_compliance.known_form(self.structure, self.params, unknowns))

    def materialized(self) -> Chain:
        """This chain with its parameter-derived arrays computed once (`derived.Derived`):
        call it at the top of a traced function that uses the model many times, and keep
        the result only there (never store it in a model that outlives the trace).  Its
        `Derived` is read only while `params` are the objects it was computed from, so a
        chain whose params are replaced later recomputes (never reads stale arrays)."""
        if _derived.current(self) is not None:
            return self
        return dataclasses.replace(self, derived=_derived.compute(self))

    @property
    def _arrays(self):
        # Without `materialized()`, recomputed at every access (a cache on the instance
        # would leak tracers between nested traces).
        d = _derived.current(self)
        return d.arrays if d is not None else state_arrays(self.structure, self.params)

    @property
    def lengths(self) -> Float[Array, " n"]:
        return self._arrays[0]

    @property
    def masses(self) -> Float[Array, " n"]:
        return self._arrays[1]

    @property
    def coms(self) -> Float[Array, " n"]:
        return self._arrays[2]

    @property
    def inertias(self) -> Float[Array, " n"]:
        return self._arrays[3]

    @property
    def shoulder_mass(self) -> Float[Array, ""]:
        return self._arrays[4]

    @property
    def arm_reach(self) -> Float[Array, ""]:
        s = self.structure
        return sum(self.params[f"{p}.length"] for p in s.arm_parts)

    @property
    def g(self) -> Float[Array, ""]:
        return self.params["g"]

    # ------------------------------------------------------------- structure
    @property
    def n(self) -> int:
        """Number of link angles in the state."""
        return len(self.link_names)

    @property
    def total_mass(self) -> Float[Array, ""]:
        d = _derived.current(self)
        return d.total_mass if d is not None else self.masses.sum() + self.shoulder_mass

    def swing_indices(self) -> tuple[int, ...]:
        return tuple(range(self.n_arm, 2 * self.n_arm)) if self.has_swing_arm else ()

    def torso_index(self) -> int | None:
        return self.n - 1 if self.has_torso else None

    def shoulder_lever(self) -> Float[Array, " n"]:
        """Lever vector of the shoulder from the support hand."""
        d = _derived.current(self)
        return d.shoulder if d is not None else _derived.shoulder_lever(self, self.lengths)

    def body_levers(self) -> tuple[Float[Array, "nb n"], Float[Array, " nb"]]:
        """Levers A (bodies x links) of every mass from the support hand, and the masses.

        Bodies are the link centres of mass (in link order) then the shoulder point mass:
        COM_b = hand + sum_j A[b, j] u(theta_j).
        """
        d = _derived.current(self)
        if d is not None:
            return d.levers
        arrays = self._arrays
        return _derived.body_levers(self, arrays, _derived.shoulder_lever(self, arrays[0]))

    def point_levers(self) -> dict[str, Float[Array, " n"]]:
        """Lever vectors (from the support hand) of the named points of the chain."""
        return _derived.point_levers(self.materialized())

    def com_lever(self) -> Float[Array, " n"]:
        A, m = self.body_levers()
        return (m @ A) / self.total_mass

    def mass_matrix_mid_swing(self) -> np.ndarray:
        """M(0) of the pinned chain, as NumPy (`compliance.mid_swing_mass_matrix`)."""
        return _compliance.mid_swing_mass_matrix(self)

    # --------------------------------------------------------------- dynamics
    def _frame(self, free: bool):
        d = _derived.current(self)
        if d is not None:
            return d.frames[free]
        return _derived.frame(self.body_levers(), self.shoulder_lever(), free)

    def mass_matrix(self, q: Float[Array, " nq"], free: bool = False) -> Float[Array, "nq nq"]:
        """The mass matrix M(q) of the pinned (q = theta) or free (q = (x, y, theta)) chain.

        Links that are not degrees of freedom in flight get a unit diagonal (and no
        coupling), so M stays invertible and their rates stay constant.
        """
        K, b = self._frame(free)
        theta = q[2:] if free else q
        d = theta[:, None] - theta[None, :]
        Mtt = K * jnp.cos(d) + jnp.diag(self.inertias)
        if not free:
            return Mtt
        keep = jnp.asarray(self.flight_dof, dtype=float)
        Mtt = Mtt + jnp.diag(1.0 - keep)
        mt = self.total_mass
        top = jnp.stack(
            [
                jnp.concatenate([jnp.stack([mt, 0.0]), b * jnp.cos(theta)]),
                jnp.concatenate([jnp.stack([0.0, mt]), b * jnp.sin(theta)]),
            ]
        )
        return jnp.concatenate([top, jnp.concatenate([top[:, 2:].T, Mtt], axis=1)], axis=0)

    def forces(
        self, q: Float[Array, " nq"], dq: Float[Array, " nq"], free: bool = False
    ) -> Float[Array, " nq"]:
        """Right-hand side f(q, dq) of M(q) ddq = f: Coriolis/centripetal and gravity."""
        K, b = self._frame(free)
        theta, dtheta = (q[2:], dq[2:]) if free else (q, dq)
        d = theta[:, None] - theta[None, :]
        f_t = -(K * jnp.sin(d)) @ dtheta**2 - self.g * b * jnp.sin(theta)
        if not free:
            return f_t
        f_x = jnp.sum(b * jnp.sin(theta) * dtheta**2)
        f_y = -jnp.sum(b * jnp.cos(theta) * dtheta**2) - self.total_mass * self.g
        return jnp.concatenate([jnp.stack([f_x, f_y]), f_t])

    def accelerations(self, q, dq, free: bool = False, mass_solve: str = "lapack"):
        """q'' from M(q) q'' = f(q, q'); `mass_solve` "unrolled" (`solve_spd`) or "lapack".

        With a compliant joint (the five-link elbows) in the chain's `elbow_form`."""
        if mass_solve not in ("lapack", "unrolled"):
            raise ValueError(f"mass_solve must be 'unrolled' or 'lapack', got {mass_solve!r}")
        if _derived.current(self) is None:  # the derived arrays once, not per use
            return self.materialized().accelerations(q, dq, free, mass_solve)
        M, f = self.mass_matrix(q, free), self.forces(q, dq, free)
        if self.structure.compliant_joint is None:
            return solve_mass(M, f, mass_solve)
        # Two exact forms of the same equations: (M + J D^T D) q'' = f directly for
        # c >= COMPLIANCE_DIRECT_MIN (J <= 19 J_ref: well conditioned; at c = 1 the plain
        # five-link solve), the null-space Schur form below it (regular at c = 0).  The
        # predicate is the model's, never batched, so `vmap` keeps the cond: only one branch
        # runs (the Schur form everywhere made five-link searches 1.3x slower).
        c = self.params[self.structure.compliance_param]
        D = self.joint_rates_matrix(free)

        def direct(M, f):
            c_safe = jnp.maximum(c, COMPLIANCE_DIRECT_MIN)
            J = compliance_reference(self.structure, self.params) * (1 - c_safe) / c_safe
            return solve_mass(M + J * (D.T @ D), f, mass_solve)

        def schur(M, f):
            return self._compliant_accelerations(M, f, free)

        if self.elbow_form == "cond":
            return jax.lax.cond(c >= COMPLIANCE_DIRECT_MIN, direct, schur, M, f)
        # A static "direct" or "schur" (a compliance known on the host) compiles one form
        # (five-link solve: 13.4k -> 9.1k StableHLO lines), still under a cond whose other
        # branch is NaN (c outside the form's range): the same XLA computation boundary, so
        # the same digits bit for bit (inlined, XLA fuses it into the integrator's stages:
        # Jacobians change in the last bit), and a stale form gives NaN, never wrong numbers.
        is_direct = self.elbow_form == "direct"
        ok = c >= (COMPLIANCE_DIRECT_MIN if is_direct else 0.0)
        form = direct if is_direct else schur
        return jax.lax.cond(ok, form, lambda M, f: jnp.full_like(f, jnp.nan), M, f)

    def joint_rates_matrix(self, free: bool = False) -> np.ndarray:
        """D (joints x nq): D q' is the relative rate of each compliant joint (one per arm,
        both alike by the hand-swap symmetry); zero rows if there is none."""
        return _compliance.joint_rates_matrix(self, free)

    def joint_inertia(self):
        """(J, c): the compliant joints' relative-rotation inertia J = J_ref (1 - c) / c
        (inf at c = 0, the locked joint) and the compliance c."""
        return _compliance.joint_inertia(self)

    def _compliant_accelerations(self, M, f, free: bool):
        """q'' at the compliant joints (`compliance.compliant_accelerations`)."""
        return _compliance.compliant_accelerations(self, M, f, free)

    def vector_field(self, free: bool, mass_solve: str = "lapack"):
        """The first-order vector field `f(t, y, args)` of the pinned or free chain."""

        def f(t, y, args):
            nq = y.shape[0] // 2
            q, dq = y[:nq], y[nq:]
            return jnp.concatenate([dq, self.accelerations(q, dq, free, mass_solve)])

        return f

    # --------------------------------------------------------------- energy
    def lagrangian_parts(self, q, dq, free: bool = False):
        """Kinetic and potential energy (J); potential is zero at the ceiling (y = 0).

        Computed from the body positions and velocities directly (not from M), so
        it is an independent check of the closed-form equations of motion.
        """
        if _derived.current(self) is None:
            return self.materialized().lagrangian_parts(q, dq, free)
        A, m = self.body_levers()
        if free:
            base, theta = q[:2], q[2:]
            dbase, dtheta = dq[:2], dq[2:]
            L = A - self.shoulder_lever()[None, :]
        else:
            base, theta = jnp.zeros(2), q
            dbase, dtheta = jnp.zeros(2), dq
            L = A
        u = jnp.stack([jnp.sin(theta), -jnp.cos(theta)], axis=-1)  # (n, 2)
        du = jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1) * dtheta[:, None]
        pos = base[None, :] + L @ u
        vel = dbase[None, :] + L @ du
        T = 0.5 * jnp.sum(m * jnp.sum(vel**2, axis=-1)) + 0.5 * jnp.sum(self.inertias * dtheta**2)
        if self.structure.compliant_joint is not None:  # 1/2 J (relative rate)^2 per joint
            rel = self.joint_rates_matrix(free=False) @ dtheta
            T = T + _compliance.joint_energy(self, jnp.sum(rel**2))
        V = self.g * jnp.sum(m * pos[:, 1])
        return T, V

    def energy(self, y: Float[Array, " ny"], free: bool = False) -> Float[Array, ""]:
        """Total mechanical energy of a pinned or free state y = (q, dq)."""
        nq = y.shape[0] // 2
        T, V = self.lagrangian_parts(y[:nq], y[nq:], free)
        return T + V

    # ------------------------------------------------------------ kinematics
    def points(self, y: Float[Array, " ny"], free: bool = False) -> dict[str, Array]:
        """Positions (2,) of the named points for a pinned or free state."""
        if _derived.current(self) is None:
            return self.materialized().points(y, free)
        nq = y.shape[0] // 2
        q = y[:nq]
        theta = q[2:] if free else q
        u = jnp.stack([jnp.sin(theta), -jnp.cos(theta)], axis=-1)
        base = q[:2] - self.shoulder_lever() @ u if free else jnp.zeros(2)
        return {k: base + v @ u for k, v in self.point_levers().items()}

    def point_velocity(self, y, name: str, free: bool = False) -> Float[Array, " 2"]:
        """Velocity (2,) of a named point."""
        nq = y.shape[0] // 2

        def pos(q):
            return self.points(jnp.concatenate([q, y[nq:]]), free)[name]

        return jax.jvp(pos, (y[:nq],), (y[nq:],))[1]

    def shoulder(self, y, free: bool = False):
        """Shoulder position and velocity."""
        nq = y.shape[0] // 2
        if free:
            return y[:2], y[nq : nq + 2]
        theta, dtheta = y[:nq], y[nq:]
        lev = self.shoulder_lever()
        pos = lev @ jnp.stack([jnp.sin(theta), -jnp.cos(theta)], axis=-1)
        vel = lev @ (jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1) * dtheta[:, None])
        return pos, vel

    def release(self, y_pinned: Float[Array, " 2n"]) -> Float[Array, " 2n+4"]:
        """Reset map pinned -> free: the shoulder becomes the base; angles and rates
        carry over, except the rates of links that are not free-flight DOFs (zeroed)."""
        n = self.n
        pos, vel = self.shoulder(y_pinned)
        keep = jnp.asarray(self.flight_dof, dtype=float)
        return jnp.concatenate([pos, y_pinned[:n], vel, y_pinned[n:] * keep])

    def anonymous(self) -> Chain:
        """The same chain with placeholder names: names are static fields, so programs are
        compiled per name; solvers use this so that renaming a model does not recompile."""
        return dataclasses.replace(
            self,
            name="chain",
            link_names=tuple(f"l{i}" for i in range(self.n)),
            joint_names=tuple(f"j{i}" for i in range(len(self.joint_names) - 1)) + ("hand",),
        )
