"""Phases on diffrax: the pinned swing and the free flight, each integrated up to
an exactly located event (a root finder refines the event time, so the event
time is differentiable by the implicit function theorem).

diffrax is imported where a phase is traced, not with this module: a process that only
runs stored programs (a warm `jaxbrach solve`, `infra.stored`) never needs it (~0.2 s)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax.numpy as jnp

from .._compat.clip_floor import diffeqsolve
from ..model.chain import Chain


class Integrator(eqx.Module):
    """How phases are integrated.

    Arguments:
        solver: a diffrax solver; None (the default): `diffrax.Dopri8()`
            (`diffrax_solver`).
        rtol: the step-size controller's relative tolerance.
        atol: its absolute tolerance.
        max_steps: integrator step cap per phase.
        t_max: longest time a phase may take before its event (s); an event not
            reached by then is reported as such.
        event_tol: tolerance of the root finder that locates event times.
        event_root: "newton" (default) or "bisection" (no linear solve in the primal
            root find).  Inside `shard_map` either needs
            `_compat.structure_checks.sharding_blind_structure_checks` (equinox 0.13.8, PR #1261).
        adjoint: diffrax adjoint; None (the default): `diffrax.ForwardMode()`, for
            `jacfwd` (`diffrax_adjoint`); `RecursiveCheckpointAdjoint` for `jacrev`.
            (`DirectAdjoint` gives wrong reverse-mode derivatives here and is refused.)
        mass_solve: how M q'' = f is solved at every stage: "lapack" (default: quick to
            compile, right for single solves) or "unrolled" (`solve_spd`: no custom calls,
            2.5x faster two-link batches on CPU, slower to compile; the search's choice).
    """

    solver: Any = None  # diffrax.AbstractSolver; None: Dopri8
    rtol: float = 1e-13
    atol: float = 1e-13
    max_steps: int = eqx.field(static=True, default=4096)
    t_max: float = 4.0
    event_tol: float = 1e-14
    event_root: str = eqx.field(static=True, default="newton")
    adjoint: Any = None  # diffrax.AbstractAdjoint; None: ForwardMode
    mass_solve: str = eqx.field(static=True, default="lapack")

    def __check_init__(self):
        if self.mass_solve not in ("lapack", "unrolled"):
            raise ValueError(f"mass_solve must be 'lapack' or 'unrolled', got {self.mass_solve!r}")
        if self.event_root not in ("newton", "bisection"):
            raise ValueError(f"event_root must be 'newton' or 'bisection', got {self.event_root!r}")
        if self.adjoint is not None:  # (a diffrax object: diffrax is imported already)
            import diffrax

            if isinstance(self.adjoint, diffrax.DirectAdjoint):
                raise ValueError(
                    "DirectAdjoint gives wrong reverse-mode derivatives through these phases; "
                    "use ForwardMode (jacfwd) or RecursiveCheckpointAdjoint (jacrev)"
                )

    def diffrax_solver(self):
        """The diffrax solver: `solver`, or `diffrax.Dopri8()`."""
        import diffrax

        return diffrax.Dopri8() if self.solver is None else self.solver

    def diffrax_adjoint(self):
        """The diffrax adjoint: `adjoint`, or `diffrax.ForwardMode()`."""
        import diffrax

        return diffrax.ForwardMode() if self.adjoint is None else self.adjoint


def precise() -> Integrator:
    """Tighter settings for reference digits (Tsit5 at 1e-14: the two-link gait to 13 digits).

    Returns:
        An `Integrator` (Tsit5, rtol = atol = 1e-14, 16384 steps per phase).
    """
    import diffrax

    return Integrator(solver=diffrax.Tsit5(), rtol=1e-14, atol=1e-14, max_steps=16384)


def field(free: bool, mass_solve: str):
    """The diffrax vector field of the pinned or free chain, the model in `args[0]`."""

    def f(t, y, args):
        model = args[0].materialized()  # its derived arrays once per trace of the field
        return model.vector_field(free, mass_solve)(t, y, None)

    return f


def event_root_finder(integ: Integrator):
    """The root finder that refines event times (`Integrator.event_root`)."""
    import optimistix as optx

    if integ.event_root == "bisection":
        return optx.Bisection(rtol=integ.event_tol, atol=integ.event_tol)
    return optx.Newton(rtol=integ.event_tol, atol=integ.event_tol)


def run_to_event(
    model: Chain,
    free: bool,
    y0,
    t0,
    cond_fn: Callable,
    direction: bool | None,
    integ: Integrator,
    extra=None,
    saveat=None,
):
    """Integrate one phase from (t0, y0) until `cond_fn(t, y, args)` crosses zero.

    `args` seen by `cond_fn` is `(model, extra)`.

    Returns:
        (t_event, y_event, reached, sol): `reached` is a bool array, False when the
        event did not happen before `t0 + integ.t_max` or the integrator failed.
    """
    import diffrax

    event = diffrax.Event(cond_fn, root_finder=event_root_finder(integ), direction=direction)
    sol = diffeqsolve(
        diffrax.ODETerm(field(free, integ.mass_solve)),
        integ.diffrax_solver(),
        t0,
        t0 + integ.t_max,
        None,
        y0,
        args=(model, extra),
        saveat=saveat if saveat is not None else diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=integ.rtol, atol=integ.atol),
        event=event,
        max_steps=integ.max_steps,
        adjoint=integ.diffrax_adjoint(),
        throw=False,
    )
    reached = sol.result == diffrax.RESULTS.event_occurred
    if saveat is None:
        return sol.ts[-1], sol.ys[-1], reached, sol
    return None, None, reached, sol


def run_to_time(model: Chain, free: bool, y0, t0, t1, integ: Integrator, saveat=None):
    """Integrate one phase over a fixed interval (verification and pictures)."""
    return _over_interval(field(free, integ.mass_solve), t0, t1, y0, (model, None), integ, saveat)


def run_for_duration(model: Chain, free: bool, y0, duration, integ: Integrator, saveat=None):
    """Integrate one phase for a given duration (negative: backwards) as one diffrax solve of
    duration * f(y) over tau in [0, 1]: the duration is an ordinary argument, differentiable
    like the state (the asymmetric whole stride's phases, whose durations are unknowns).

    Arguments:
        model: the chain.
        free: the free flight (True) or the pinned swing.
        y0: the initial state.
        duration: the time to integrate over (s).
        integ: the integrator settings.
        saveat: diffrax's `SaveAt` in tau (None: the end state).

    Returns:
        The diffrax solution (`throw=False`: check `sol.result`); its times are tau.
    """
    f = field(free, integ.mass_solve)

    def scaled(tau, y, args):
        return args[1] * f(tau, y, (args[0], None))

    return _over_interval(scaled, 0.0, 1.0, y0, (model, duration), integ, saveat)


def _over_interval(vector_field, t0, t1, y0, args, integ: Integrator, saveat):
    """One diffrax solve of `vector_field(t, y, args)` from t0 to t1 with `integ`'s solver,
    step-size controller, step cap and adjoint; `saveat` None: the end state."""
    import diffrax

    return diffeqsolve(
        diffrax.ODETerm(vector_field),
        integ.diffrax_solver(),
        t0,
        t1,
        None,
        y0,
        args=args,
        saveat=saveat if saveat is not None else diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=integ.rtol, atol=integ.atol),
        max_steps=integ.max_steps,
        adjoint=integ.diffrax_adjoint(),
        throw=False,
    )


# --- event functions (`t, y, args` by those names, as diffrax requires) -------


_TINY = 1e-300  # > 0: where a condition is exactly 0, `down_as_up` says "crossed"


def down_as_up(g):
    """A value whose upward crossing (diffrax, direction True: sign(old) <= 0 and
    sign(new) > 0) is exactly a downward crossing of `g` (direction False: sign(old) > 0
    and sign(new) <= 0): -g, and a tiny positive number where g is exactly 0 (-0 would
    not count as above zero); NaN stays NaN (neither crosses).  Its root and its
    derivative are g's negated, so Newton's steps on it are g's bit for bit.  It lets two
    conditions that are never on together, one downward and one upward, be one condition
    (`stages._either`)."""
    return -g + jnp.where(g == 0, _TINY, 0.0)


def release_gap(y, release, sign=None):
    """The release condition, the one definition every release event uses:
    (sign *) theta_1 - theta_rel, zero at release (an upcrossing).  `sign` (+1 or -1, for a
    swing in either direction) is left out where the swing is forward."""
    return (y[0] if sign is None else sign * y[0]) - release


def cond_release(t, y, args, **kwargs):
    """theta_1 - theta_rel (`release_gap`): zero at release (upcrossing)."""
    model, release = args
    return release_gap(y, release)


def cond_rate1(t, y, args, **kwargs):
    """sign * dtheta_1 (downcrossing at the next zero of dtheta_1)."""
    model, sign = args
    return sign * y[model.n]


def cond_shoulder_vy_pinned(t, y, args, **kwargs):
    """sign * vertical shoulder velocity in the pinned swing."""
    model, sign = args
    return sign * model.shoulder(y)[1][1]


def cond_apex(t, y, args, **kwargs):
    """Vertical velocity of the shoulder in flight (downcrossing at the apex)."""
    model, _ = args
    return y[model.n + 3]
