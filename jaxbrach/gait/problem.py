"""The shooting problem: any selection of unknowns -> the symmetry residual at the section.

A gait's *point* is the vector p = (rates..., theta_rel in rad for ricochet; docs/physics.md,
"Sections and conditions") plus the model's named physical parameters.  A `ShootingProblem`
picks which of them are unknowns (any of the rates, the release angle and named parameters:
square or not) and holds the others at given values, so that one residual serves Newton
(square), the search (square, batched) and continuation (k conditions in k + 1 unknowns).
"""

from __future__ import annotations

from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..hybrid.phases import Integrator
from ..infra.arrays import host_array, host_stack, traced
from ..model.chain import Chain
from .gaits import Gait
from .shooting import HalfStride, residual
from .symmetry import condition_labels, n_conditions

RELEASE = "release"


def rate_name(i: int) -> str:
    """The unknown name of rate i (0-based): "rate:1" for the first."""
    return f"rate:{i + 1}"


class ShootingProblem(eqx.Module):
    """The symmetry residual at the section as a function of chosen unknowns.

    Arguments:
        model: the chain (its parameters are the values of held parameters).
        gait: the gait.
        unknowns: names of the unknowns, in the order of `u`: "rate:I" (1-based), "release"
            (theta_rel in radians; ricochet only) and named model parameters
            (`model.parameters()`).

    `residual(u, point)` takes the unknowns `u` (k,) and the gait's point `point` = (rates...,
    theta_rel) whose held entries are used (its entries for unknowns are ignored); it is
    pure JAX, for optimistix, `jax.jacfwd`, `jax.jacrev` (with
    `Integrator(adjoint=diffrax.RecursiveCheckpointAdjoint())`) and `vmap`.
    """

    model: Chain
    gait: Gait = eqx.field(static=True)
    unknowns: tuple[str, ...] = eqx.field(static=True)

    def __check_init__(self):
        known = self.names()
        bad = [u for u in self.unknowns if u not in known]
        if bad:
            raise ValueError(
                f"{self.model.name} {self.gait.kind}: unknown(s) {bad} are not among "
                f"{', '.join(known)}"
            )
        if len(set(self.unknowns)) != len(self.unknowns):
            raise ValueError(f"unknowns must be distinct, got {self.unknowns}")

    def names(self) -> tuple[str, ...]:
        """Every name an unknown may have for this model and gait."""
        rates = tuple(rate_name(i) for i in range(self.model.n))
        release = (RELEASE,) if self.gait.ricochet else ()
        return rates + release + self.model.structure.names()

    @property
    def n_conditions(self) -> int:
        return n_conditions(self.model)

    @property
    def square(self) -> bool:
        return len(self.unknowns) == self.n_conditions

    def point_index(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions in u, positions in the point) of the rate and release unknowns."""
        pos = {rate_name(i): i for i in range(self.model.n)}
        pos[RELEASE] = self.model.n
        pairs = [(k, pos[u]) for k, u in enumerate(self.unknowns) if u in pos]
        return np.asarray([a for a, _ in pairs], int), np.asarray([b for _, b in pairs], int)

    def place(self, u, point) -> tuple[Chain, Float[Array, " P"]]:
        """The model and the point with the unknowns `u` put in."""
        iu, ip = self.point_index()
        point = jnp.asarray(point, float)
        if iu.size:
            point = point.at[ip].set(u[iu])
        params = dict(self.model.params)
        for k, name in enumerate(self.unknowns):
            if name in params:
                params[name] = u[k]
        model = eqx.tree_at(lambda m: m.params, self.model, params)
        if self.model.structure.compliance_param in self.unknowns:  # traced: both forms
            model = model.with_elbow_form("cond")
        return model, point

    def pack(self, point, model: Chain | None = None) -> Float[Array, " k"]:
        """The unknowns' values at a point (and the model's parameters)."""
        model = self.model if model is None else model
        point = host_array(point)
        idx = {rate_name(i): i for i in range(model.n)}
        idx[RELEASE] = model.n
        u = host_stack([point[idx[u]] if u in idx else model.params[u] for u in self.unknowns])
        return u if traced(u) else jax.device_put(u)  # a jax array, and no program run

    def residual_and_half(self, u, point, integ: Integrator) -> tuple[Array, HalfStride, Array]:
        """(residual, half stride, full point) at the unknowns u."""
        model, p = self.place(u, point)
        res, hs = residual(model, self.gait, p, integ)
        return res, hs, p

    def residual(self, u, point, integ: Integrator = Integrator()) -> Float[Array, " c"]:
        """The symmetry residual (conditions of `condition_labels`) at the unknowns u."""
        return self.residual_and_half(u, point, integ)[0]

    def check_square(self) -> None:
        """Refuse a non-square system, saying what to fix (Newton needs a square one)."""
        n_free, n_cond = len(self.unknowns), self.n_conditions
        if n_free == n_cond:
            return
        labels = ", ".join(condition_labels(self.model)) or "none"
        if n_free > n_cond:
            hint = (
                f"the solutions form a {n_free - n_cond}-parameter family: fix "
                f"{n_free - n_cond} more unknown(s) (Python: fix_rates=[...] with 0-based "
                "indices"
                + (", or hold the release angle" if self.gait.ricochet else "")
                + "; command line: --fix-rate I=VALUE, 1-based"
                + (", or --release DEG" if self.gait.ricochet else "")
                + ")"
            )
        else:
            hint = (
                f"free {n_cond - n_free} more unknown(s) (Python: fewer fix_rates, or "
                "free_release=True; command line: fewer --fix-rate)"
            )
        free = ", ".join(u.replace("rate:", "rate ") for u in self.unknowns) or "none"
        raise ValueError(
            f"{self.model.name} {self.gait.kind}: {n_free} free unknown(s) ({free}) but "
            f"{n_cond} condition(s) ({labels}); {hint}"
        )


def unknowns_from_mask(model: Chain, gait: Gait, free: Sequence[bool]) -> tuple[str, ...]:
    """Unknown names from a mask over (rates..., release)."""
    names = [rate_name(i) for i in range(model.n)] + ([RELEASE] if gait.ricochet else [])
    return tuple(n for n, f in zip(names, free) if f)
