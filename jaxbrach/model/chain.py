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

from ..infra.jit import jit
from .segments import Link

G = 9.81


class Chain(eqx.Module):
    """A planar brachiating chain: parameters as arrays, structure as static fields.

    Build one with `Chain.build` (or a builder such as `jaxbrach.five_link()`).

    Fields (arrays, one entry per *state* link, in MODELS.md order):
        lengths, masses, coms, inertias: as for `Link`; `coms` is measured from
            the link's shoulder-side end.
        shoulder_mass: a point mass at the shoulder (kg).
        arm_reach: length of one whole arm (m); the reach of a massless swing arm.
        g: gravity (m/s^2).
    """

    name: str = eqx.field(static=True)
    link_names: tuple[str, ...] = eqx.field(static=True)
    joint_names: tuple[str, ...] = eqx.field(static=True)
    n_arm: int = eqx.field(static=True)
    has_swing_arm: bool = eqx.field(static=True)
    has_torso: bool = eqx.field(static=True)
    flight_dof: tuple[bool, ...] = eqx.field(static=True)
    lengths: Float[Array, " n"]
    masses: Float[Array, " n"]
    coms: Float[Array, " n"]
    inertias: Float[Array, " n"]
    shoulder_mass: Float[Array, ""]
    arm_reach: Float[Array, ""]
    g: Float[Array, ""]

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
    ) -> Chain:
        """Build a chain from one arm (links listed from the shoulder outward),
        an optional torso hinged at the shoulder and an optional shoulder point mass.

        Both arms are copies of `arm` (the hand-swap symmetry needs them equal).
        If every arm link is massless the swing arm is not a degree of freedom
        and is left out of the state (it is placed for free at the catch).

        Raises:
            ValueError: for an empty arm, a chain with no mass, or a link whose
                motion moves no mass in the pinned swing.
        """
        arm = tuple(arm)
        if not arm:
            raise ValueError("a chain needs at least one arm link")
        if joint_names is None:
            joint_names = tuple(f"joint {i + 1}" for i in range(len(arm) - 1)) + ("hand",)
        joint_names = tuple(joint_names)
        if len(joint_names) != len(arm):
            raise ValueError(
                f"joint_names needs one name per arm link ({len(arm)}), got {len(joint_names)}"
            )
        has_swing = not all(link.massless for link in arm)
        has_torso = torso is not None
        support = arm[::-1]
        links = list(support) + (list(arm) if has_swing else []) + ([torso] if has_torso else [])
        k = len(arm)
        names = tuple(
            [f"support {link.name}" for link in support]
            + ([f"swing {link.name}" for link in arm] if has_swing else [])
            + ([torso.name] if has_torso else [])
        )
        total = sum(link.mass for link in links) + shoulder_mass
        if total <= 0:
            raise ValueError("the chain has no mass: give a link or the shoulder some mass")
        chain = cls(
            name=name,
            link_names=names,
            joint_names=joint_names,
            n_arm=k,
            has_swing_arm=has_swing,
            has_torso=has_torso,
            flight_dof=(True,) * len(links),
            lengths=jnp.asarray([link.length for link in links], dtype=float),
            masses=jnp.asarray([link.mass for link in links], dtype=float),
            coms=jnp.asarray([link.com for link in links], dtype=float),
            inertias=jnp.asarray([link.inertia for link in links], dtype=float),
            shoulder_mass=jnp.asarray(shoulder_mass, dtype=float),
            arm_reach=jnp.asarray(sum(link.length for link in arm), dtype=float),
            g=jnp.asarray(g, dtype=float),
        )
        # Which links move mass: decided once, from the concrete parameters.
        pinned, free = (np.asarray(w) for w in _column_weights(chain))
        if np.any(pinned <= 0):
            bad = [n for n, w in zip(names, pinned) if w <= 0]
            raise ValueError(
                f"link(s) {bad} move no mass in the pinned swing: give them mass or "
                "something beyond them"
            )
        return dataclasses.replace(chain, flight_dof=tuple(bool(w > 0) for w in free))

    # ------------------------------------------------------------- structure
    @property
    def n(self) -> int:
        """Number of link angles in the state."""
        return len(self.link_names)

    @property
    def total_mass(self) -> Float[Array, ""]:
        return jnp.sum(self.masses) + self.shoulder_mass

    def swing_indices(self) -> tuple[int, ...]:
        return tuple(range(self.n_arm, 2 * self.n_arm)) if self.has_swing_arm else ()

    def torso_index(self) -> int | None:
        return self.n - 1 if self.has_torso else None

    def shoulder_lever(self) -> Float[Array, " n"]:
        """Lever vector of the shoulder from the support hand."""
        mask = np.zeros(self.n)
        mask[: self.n_arm] = 1.0
        return self.lengths * mask

    def body_levers(self) -> tuple[Float[Array, "nb n"], Float[Array, " nb"]]:
        """Levers A (bodies x links) of every mass from the support hand, and the masses.

        Bodies are the link centres of mass (in link order) then the shoulder point mass:
        COM_b = hand + sum_j A[b, j] u(theta_j).
        """
        n, k = self.n, self.n_arm
        sh = self.shoulder_lever()
        rows = []
        for i in range(k):  # support link i, from the hand; lever to its COM
            below = np.zeros(n)
            below[:i] = 1.0
            own = np.zeros(n)
            own[i] = 1.0
            rows.append(self.lengths * below + (self.lengths - self.coms) * own)
        for a, i in enumerate(self.swing_indices()):
            before = np.zeros(n)
            before[k : k + a] = 1.0
            own = np.zeros(n)
            own[i] = 1.0
            rows.append(sh + self.lengths * before + self.coms * own)
        if self.has_torso:
            own = np.zeros(n)
            own[n - 1] = 1.0
            rows.append(sh + self.coms * own)
        rows.append(sh)  # the shoulder point mass
        A = jnp.stack(rows)
        m = jnp.concatenate([self.masses, self.shoulder_mass[None]])
        return A, m

    def point_levers(self) -> dict[str, Float[Array, " n"]]:
        """Lever vectors (from the support hand) of the named points of the chain."""
        n, k = self.n, self.n_arm
        pts: dict[str, Array] = {"support hand": jnp.zeros(n)}
        support_joints = ["support " + j for j in self.joint_names[::-1][1:]] + ["shoulder"]
        for i in range(k):
            mask = np.zeros(n)
            mask[: i + 1] = 1.0
            pts[support_joints[i]] = self.lengths * mask
        sh = pts["shoulder"]
        for a, i in enumerate(self.swing_indices()):
            mask = np.zeros(n)
            mask[k : i + 1] = 1.0
            pts["swing " + self.joint_names[a]] = sh + self.lengths * mask
        if self.has_torso:
            mask = np.zeros(n)
            mask[n - 1] = 1.0
            pts["hips"] = sh + self.lengths * mask
        A, _ = self.body_levers()
        for i, name in enumerate(self.link_names):
            pts[f"com {name}"] = A[i]
        pts["com"] = self.com_lever()
        return pts

    def com_lever(self) -> Float[Array, " n"]:
        A, m = self.body_levers()
        return (m @ A) / self.total_mass

    def _column_weights(self, free: bool) -> Float[Array, " n"]:
        A, m = self.body_levers()
        L = A - self.shoulder_lever()[None, :] if free else A
        return m @ (L**2) + self.inertias

    def mass_matrix_mid_swing(self) -> np.ndarray:
        """M(0) of the pinned chain (all angles 0), as NumPy: one compiled call."""
        return np.asarray(_mass_matrix_zero(self))

    # --------------------------------------------------------------- dynamics
    def _frame(self, free: bool):
        A, m = self.body_levers()
        L = A - self.shoulder_lever()[None, :] if free else A
        K = L.T @ (m[:, None] * L)
        b = L.T @ m
        return K, b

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
        """q'' from M(q) q'' = f(q, q'); `mass_solve` "unrolled" (`solve_spd`) or "lapack"."""
        M, f = self.mass_matrix(q, free), self.forces(q, dq, free)
        if mass_solve == "lapack":
            return jnp.linalg.solve(M, f)
        if mass_solve != "unrolled":
            raise ValueError(f"mass_solve must be 'unrolled' or 'lapack', got {mass_solve!r}")
        return solve_spd(M, f)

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
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = jnp.sqrt(M[j, j] - sum(L[j][k] ** 2 for k in range(j)))
        L[j][j] = d
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum(L[i][k] * L[j][k] for k in range(j))) / d
    y = []
    for i in range(n):
        y.append((b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return jnp.stack(x)


@jit
def _column_weights(chain: Chain):
    """(pinned, free) column weights in one compiled call (op by op, build would compile
    some twenty tiny programs: ~0.5 s of a cold start)."""
    return chain._column_weights(free=False), chain._column_weights(free=True)


@jit
def _mass_matrix_zero(chain: Chain):
    return chain.mass_matrix(jnp.zeros(chain.n))
