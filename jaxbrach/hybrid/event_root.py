"""The stride map's event-time root finder (`stages.run_phase`): Newton started at the
step's start, and the normal-equations step that lets the stride map be a stored program."""

from __future__ import annotations

import jax.numpy as jnp
import lineax as lx
import optimistix as optx

from .phases import Integrator, event_root_finder

EVENT_F_FLOOR = 100.0  # x event_tol: an event value this small counts as a root (rounding)


class NewtonFromStepStart(optx.Newton):
    """Newton for event times, started at the start of the step where the event's sign
    changed (diffrax starts it at the step's end).  A hand that rises through the ceiling
    and peaks within one step has its height condition positive and falling at the step's
    end: Newton from there runs off the bracket and fails (a perturbed two-link gait at
    +1e-3 energy did); from the step's start the condition is negative and rising, and on
    a concave rise Newton converges monotonically to the upward crossing.  For the other
    (transversal) events either end converges to the same root.  Upstream: diffrax starts
    the event root find at the step's end (a PR to start it at the step's start,
    patrick-kidger/diffrax#644, was closed unmerged).  Scoped: only the stride map's
    phases (`run_phase`) use it; the shooting half stride keeps diffrax's own root find.

    Where Newton's first step from the step's start leaves the bracket (optimistix clips
    it back to the start, where Newton would stay until max_steps), the second starts
    from the step's end instead: a massless arm's catch in flight (`stages.cond_normal`,
    falling through zero after its peak near the apex) whose step began while the
    condition was still rising (the point mass released at 45 deg at rate 5 1/s did).

    It also stops once the time step is below tolerance with the event value within
    EVENT_F_FLOOR x atol of zero: a hand velocity of ~10 m/s is known to ~1e-14 m/s only,
    so Newton's plain test |f| <= atol = 1e-14 can fail at the root itself (a trough of a
    perturbed two-link swing did, after four missed strides)."""

    def step(self, fn, y, args, options, state, tags):
        lower, first = options.get("lower"), getattr(state, "step", None)  # optimistix 0.1
        if lower is not None and first is not None:
            y = jnp.where(first == 0, lower, y)
            upper = options.get("upper")
            if upper is not None:  # the first step ran out of the bracket: clipped back
                y = jnp.where((first == 1) & (y == lower), upper, y)
        return super().step(fn, y, args, options, state, tags)

    def terminate(self, fn, y, args, options, state, tags):
        done, result = super().terminate(fn, y, args, options, state, tags)
        diffsize, f = getattr(state, "diffsize", None), getattr(state, "f", None)
        if diffsize is None or f is None:
            return done, result
        located = (diffsize < 1.0) & (self.norm(f) <= EVENT_F_FLOOR * self.atol)
        return done | located, result


# The event conditions reach the root finder as one vector (a value per event, 0 where
# masked) of the scalar time: a (k, 1) Jacobian, least squares.  lineax's automatic
# choice for it is QR, whose `ormqr` custom call jax.export refuses to store ("no
# compatibility guarantees"); the normal equations (1 x 1, Cholesky: potrf, stable) give
# the same Newton step, so the stride map can be a stored program (`infra.stored`).
EVENT_LINEAR_SOLVER = lx.Normal(lx.Cholesky())


def stride_event_root_finder(integ: Integrator):
    """The root finder of the stages' vector of event conditions (`Integrator.event_root`):
    Newton from the step's start on the normal equations, or `event_root_finder`'s."""
    if integ.event_root == "newton":
        return NewtonFromStepStart(
            rtol=integ.event_tol, atol=integ.event_tol, linear_solver=EVENT_LINEAR_SOLVER
        )
    return event_root_finder(integ)
