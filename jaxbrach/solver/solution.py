"""`Solution`: a solved (or failed) gait that describes itself."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.shooting import HalfStride, initial_state
from ..infra.arrays import traced
from ..model.chain import Chain
from .results import RESULTS, code, result_name

REPR_BATCH_ROWS = 5  # members listed by the repr of a batch of solutions


class Solution(eqx.Module):
    """A solved (or failed) symmetric gait.

    Attributes:
        params: (rates..., theta_rel in rad for ricochet), the full parameter vector.
        residual: the symmetry conditions at the section (NaN where an event was not
            reached).
        residual_max: max |residual|.
        iterations: Newton steps taken.
        result: a `RESULTS` item (compare with `jaxbrach.RESULTS.successful`; its name is
            `result_name`).
        half: the half stride (release and section times and states).
        value: the solved unknowns, in the problem's order (for named-parameter unknowns:
            their solved values; `params` holds the rates and release only).
        model: the model solved (`jaxbrach.solve` fills it in; None from `solve_problem`).
        gait: the gait solved (likewise).

    The attributes `rates`, `release_deg`, `release_rad`, `period`, `stride_length` and
    `energy` need no model passed again.  Under `jax.vmap` every field gains the batch axis
    (the model's parameters too); `len(sol)` is then the batch size.
    """

    params: jnp.ndarray
    residual: jnp.ndarray
    residual_max: jnp.ndarray
    iterations: jnp.ndarray
    result: RESULTS
    half: HalfStride
    value: jnp.ndarray
    model: Chain | None = None
    gait: Gait | None = eqx.field(static=True, default=None)

    @property
    def converged(self):
        """Whether Newton converged (a bool array for a batch; NumPy where concrete: an eager
        comparison of equinox enumeration items would be a small jax program of its own)."""
        value = self.result._value
        if traced(value) or not getattr(value, "is_fully_addressable", True):  # (multi-process)
            return self.result == RESULTS.successful
        return np.asarray(value) == code("successful")

    @property
    def result_name(self) -> str:
        """The result code's name ("successful", "newton_failed", ...)."""
        return result_name(self.result)

    @property
    def message(self) -> str:
        """What the result code says (and how to fix it)."""
        return RESULTS[self.result]

    # ------------------------------------------------------------ self-description
    def _known(self) -> tuple[Chain, Gait]:
        if self.model is None or self.gait is None:
            raise ValueError(
                "this Solution does not know its model and gait (it came from solve_problem); "
                "use jaxbrach.solution_report(model, gait, sol)"
            )
        return self.model, self.gait

    @property
    def batched(self) -> bool:
        """Whether this is a batch of solutions (from `jax.vmap`)."""
        return jnp.ndim(self.params) > 1

    def __len__(self) -> int:
        if not self.batched:
            raise TypeError("a single Solution has no len(); a batch from jax.vmap has")
        return int(jnp.shape(self.params)[0])

    @property
    def rates(self) -> jnp.ndarray:
        """The mid-swing rates theta_dot_1..n (1/s)."""
        model, _ = self._known()
        return self.params[..., : model.n]

    @property
    def release_rad(self):
        """The release angle theta_rel (rad) of a ricochet gait released at an angle, else
        None."""
        model, gait = self._known()
        if not gait.ricochet or gait.release_on != "angle":
            return None
        return self.params[..., model.n]

    @property
    def release_deg(self):
        """The release angle theta_rel (degrees), or None (see `release_rad`)."""
        rad = self.release_rad
        return None if rad is None else jnp.degrees(rad)

    @property
    def period(self) -> jnp.ndarray:
        """The stride period (s): twice the half stride's time to the section."""
        return 2.0 * self.half.t_section

    @property
    def stride_period(self) -> jnp.ndarray:
        """`period` by the name the JSON gives it (`solve --json`'s `stride_period`)."""
        return self.period

    @property
    def stride_length(self) -> jnp.ndarray:
        """The stride length (m): the distance between consecutive handholds, twice the
        shoulder's x at the section (the reversing symmetry's mirror line)."""
        model, gait = self._known()

        def one(m, y):
            return 2.0 * m.shoulder(y, gait.ricochet)[0][0]

        return self._map(one, self.half.y_section)

    @property
    def energy(self) -> jnp.ndarray:
        """The total mechanical energy (J, zero potential at the ceiling)."""
        model, _ = self._known()
        return self._map(lambda m, r: m.energy(initial_state(m, r)), self.rates)

    def _map(self, f, x):
        """f(model, x), over the batch axis of a batch."""
        if not self.batched:
            return f(self.model, x)
        axes = jax.tree.map(lambda leaf: 0 if jnp.ndim(leaf) else None, self.model)
        return eqx.filter_vmap(f, in_axes=(axes, 0))(self.model, x)

    def __repr__(self) -> str:
        if traced(self):
            return f"Solution(traced, params shape {jnp.shape(self.params)})"
        if self.model is None or self.gait is None:
            return (
                f"Solution({result_name(self.result) if not self.batched else 'batch'}, "
                f"params={np.asarray(self.params)}, residual_max={np.asarray(self.residual_max)})"
            )
        return _batch_repr(self) if self.batched else _single_repr(self)


def _gait_text(model: Chain, gait: Gait, release_deg) -> str:
    text = f"{model.name} {gait.kind}"
    if gait.ricochet and release_deg is not None:
        text += f" released at {float(release_deg):.6g} deg"
    elif gait.crossing != 1:
        text += f", crossing {gait.crossing}"
    return text


def _single_repr(sol: Solution) -> str:
    model, gait = sol.model, sol.gait
    rel = sol.release_deg
    lines = [f"Solution: {_gait_text(model, gait, rel)}: {sol.result_name}"]
    width = max(len(n) for n in model.link_names)
    for name, r in zip(model.link_names, np.asarray(sol.rates)):
        lines.append(f"  rate {name:<{width}}  {r: .12g} 1/s")
    if gait.ricochet and gait.release_on == "rate":
        lines.append(f"  release rate {float(sol.params[model.n]):.6g} 1/s")
    lines.append(f"  residual_max {float(sol.residual_max):.2e} after {int(sol.iterations)} steps")
    if bool(sol.converged):
        lines.append(
            f"  period {float(sol.period):.6g} s, stride_length {float(sol.stride_length):.6g} m"
            f", energy {float(sol.energy):.6g} J"
        )
    else:
        lines.append(f"  {sol.message}")
    return "\n".join(lines)


def _batch_repr(sol: Solution) -> str:
    model, gait = sol.model, sol.gait
    conv = np.asarray(sol.converged)
    names = [result_name(int(c)) for c in np.asarray(sol.result._value)]
    lines = [
        f"Solution batch: {len(sol)} x {_gait_text(model, gait, None)}, "
        f"{int(conv.sum())} successful"
    ]
    rates = np.asarray(sol.rates)
    rmax = np.asarray(sol.residual_max)
    for i in range(min(len(sol), REPR_BATCH_ROWS)):
        shown = ", ".join(f"{r:.6g}" for r in rates[i])
        lines.append(f"  [{i}] {names[i]:<16} rates ({shown})  residual_max {rmax[i]:.1e}")
    if len(sol) > REPR_BATCH_ROWS:
        lines.append(f"  ... {len(sol) - REPR_BATCH_ROWS} more")
    return "\n".join(lines)


def unpack_solution(sol, model: Chain | None = None, gait: Gait | None = None, name="solution"):
    """(model, gait, point) of a `Solution` from `jaxbrach.solve`, for the functions that
    take a gait's point: its own model and gait, or, where given, `model` and `gait`
    checked to be its own (a solution of another model or gait is refused by name).

    Raises:
        TypeError: `sol` is not a Solution.
        ValueError: a batch, a Solution that does not know its model (from
            `solve_problem`) with none given, or another model's or gait's solution.
    """
    if not isinstance(sol, Solution):
        raise TypeError(f"{name} must be a Solution of jaxbrach.solve, got {type(sol).__name__}")
    if np.ndim(sol.params) != 1:
        raise ValueError(
            f"{name} is a batch of solutions: pass one (jax.tree.map(lambda x: x[i], ...))"
        )
    m = sol.model if model is None else model
    g = sol.gait if gait is None else gait
    if m is None or g is None:
        raise ValueError(
            f"{name} does not know its model and gait (it came from solve_problem): pass them"
        )
    if sol.model is not None and (sol.model.name, sol.model.n) != (m.name, m.n):
        raise ValueError(
            f"{name} is a gait of the {sol.model.name} model, not of {m.name}: pass its own "
            f"model ({name}.model)"
        )
    if sol.gait is not None and sol.gait != g:
        raise ValueError(f"{name} is a {sol.gait.kind} gait, not {g.kind}: pass {name}.gait")
    return m, g, np.asarray(sol.params, float)
