"""Pure stage functions of a whole stride: event conditions, one phase integrated to the
first of several events, the crossing back-located onto the ceiling, the catch (with its
place for a plastic impulse) and the hand swaps.

Everything here is a pure JAX function of arrays (no host round trips), so the stride map
built from it (`jaxbrach.analysis.stride_map`) jits, vmaps and differentiates.

States: pinned y = (theta, dtheta) (2n) with the support hand at the origin; free
y = (x, y, theta, dx, dy, dtheta) (2n + 4) with (x, y) the shoulder, in the frame of the hold
that was released (so world x = hold x + frame x).

Event arguments: every condition is called as `cond(t, y, args)` with
`args = (model, EventArgs)`; a disabled condition returns the constant 1.0, which never
changes sign, so one compiled phase serves every combination of enabled events.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from ..gait.symmetry import swap_pairs, wrap
from ..model.chain import Chain
from .phases import Integrator, event_root_finder, field


class Kin(eqx.Module):
    """Lever vectors (from the support hand) of the swing hand and the shoulder, computed
    once per stride, so that the event conditions (traced many times by diffrax) are a dot
    product each instead of the chain's full kinematics.  `reach`: one arm's length."""

    hand: jax.Array
    shoulder: jax.Array
    reach: jax.Array

    @classmethod
    def of(cls, model: Chain) -> Kin:
        model = model.materialized()
        sh = model.shoulder_lever()
        hand = model.point_levers()["swing hand"] if model.has_swing_arm else sh
        return cls(jnp.asarray(hand), jnp.asarray(sh), jnp.asarray(model.arm_reach))


class EventArgs(eqx.Module):
    """Traced switches and numbers seen by the event conditions of one phase.

    kin: the chain's levers (`Kin`); massive: static, whether the hands have mass.
    sign: +1/-1, the direction of travel (sign of theta_1's rate at the stride's start).
    release: theta_rel (rad, > 0); release when sign * theta_1 = theta_rel.
    delta: catch tolerance (m): a swing-hand peak within delta of the ceiling is a catch.
    cross, peak, trough, rest, rel, back, end, fall: which conditions are on (bools).
    """

    kin: Kin
    massive: bool = eqx.field(static=True)
    sign: jax.Array
    release: jax.Array
    delta: jax.Array
    cross: jax.Array
    peak: jax.Array
    trough: jax.Array
    rest: jax.Array
    rel: jax.Array
    back: jax.Array
    end: jax.Array
    fall: jax.Array


# Event indices of the pinned phase (tuple order = diffrax's priority within one step).
P_CROSS, P_PEAK, P_TROUGH, P_REST, P_RELEASE, P_BACK, P_END = range(7)
# ... and of the free flight.
F_CROSS, F_PEAK, F_TROUGH, F_NORMAL, F_FALL = range(5)

_OFF = 1.0  # value of a disabled condition: never crosses zero


def _split(y, free: bool):
    nq = y.shape[0] // 2
    if free:
        return y[2:nq], y[nq + 2 :], y[:2], y[nq : nq + 2]
    return y[:nq], y[nq:], None, None


def _dirs(theta, dtheta):
    u = jnp.stack([jnp.sin(theta), -jnp.cos(theta)], axis=-1)
    du = jnp.stack([jnp.cos(theta), jnp.sin(theta)], axis=-1) * dtheta[:, None]
    return u, du


def swing_hand(kin: Kin, y, free: bool):
    """(height, vertical velocity, velocity (2,), position (2,)) of the swing hand (as
    `Chain.points` / `point_velocity` give them; tested against them)."""
    theta, dtheta, base, dbase = _split(y, free)
    u, du = _dirs(theta, dtheta)
    if free:
        lev = kin.hand - kin.shoulder
        pos, vel = base + lev @ u, dbase + lev @ du
    else:
        pos, vel = kin.hand @ u, kin.hand @ du
    return pos[1], vel[1], vel, pos


def free_hand_height(kin: Kin, y, free: bool, massive: bool):
    """Highest hand not holding the ceiling (pinned: the swing hand; flight: both).
    Massless arms have no hands in the state: 0 (their hands touch only at holds)."""
    if not massive:
        return jnp.zeros(())
    h = swing_hand(kin, y, free)[0]
    if not free:
        return h
    theta, _, base, _ = _split(y, free)
    support = base[1] + kin.shoulder @ jnp.cos(theta)  # support hand = base - levers @ u
    return jnp.maximum(h, support)


# --- event conditions (`t, y, args` by those names, as diffrax requires) -----------


def _on(flag, value):
    return jnp.where(flag, value, _OFF)


def _hand_cond(free: bool, flag: str, what: str):
    """Swing-hand conditions: "height" (h - delta: up, the hand rose through the ceiling)
    or "vy" (its vertical velocity: down at a peak, up at a trough)."""

    def cond(t, y, args, **kwargs):
        _, ea = args
        if not ea.massive:
            return jnp.asarray(_OFF)
        h, vy, _, _ = swing_hand(ea.kin, y, free)
        return _on(getattr(ea, flag), h - ea.delta if what == "height" else vy)

    return cond


def cond_rest(t, y, args, **kwargs):
    """sign * dtheta_1 (down): the shoulder of a massless arm at rest."""
    model, ea = args
    return _on(ea.rest, ea.sign * y[model.n])


def cond_release(t, y, args, **kwargs):
    """sign * theta_1 - theta_rel (up)."""
    model, ea = args
    return _on(ea.rel, ea.sign * y[0] - ea.release)


def cond_back(t, y, args, **kwargs):
    """sign * sin(theta_1) (down): the swing came back through the vertical."""
    model, ea = args
    return _on(ea.back, ea.sign * jnp.sin(y[0]))


def cond_end(t, y, args, **kwargs):
    """sign * sin(theta_1) (up): the end-of-stride section theta_1 = 0 (mod 2 pi)."""
    model, ea = args
    return _on(ea.end, ea.sign * jnp.sin(y[0]))


def _normal_gap(reach, y):
    """Shoulder height + reach * (upward normal to the shoulder's velocity)_y: zero when
    the ceiling is one arm length from the shoulder along that normal."""
    nq = y.shape[0] // 2
    vx, vy = y[nq], y[nq + 1]
    speed = jnp.sqrt(vx**2 + vy**2 + 1e-300)
    return y[1] + reach * jnp.abs(vx) / speed


def cond_normal(t, y, args, **kwargs):
    """Massless arm in flight (down): it can reach the ceiling along the velocity normal."""
    _, ea = args
    if ea.massive:
        return jnp.asarray(_OFF)
    return _on(ea.cross, _normal_gap(ea.kin.reach, y))


def cond_fall(t, y, args, **kwargs):
    """Flight (down): the shoulder more than one arm below the ceiling, no hold in reach."""
    _, ea = args
    return _on(ea.fall, y[1] + ea.kin.reach)


PINNED_EVENTS = (
    _hand_cond(False, "cross", "height"),
    _hand_cond(False, "peak", "vy"),
    _hand_cond(False, "trough", "vy"),
    cond_rest,
    cond_release,
    cond_back,
    cond_end,
)
PINNED_DIRECTIONS = (True, False, True, False, True, False, True)
FLIGHT_EVENTS = (
    _hand_cond(True, "cross", "height"),
    _hand_cond(True, "peak", "vy"),
    _hand_cond(True, "trough", "vy"),
    cond_normal,
    cond_fall,
)
FLIGHT_DIRECTIONS = (True, False, True, False, False)


# --- one phase ---------------------------------------------------------------------


class Phase(eqx.Module):
    """The end of one phase: time, state, which event (index; -1 none), diffrax result
    (0 event, 1 no event before t_max, 2 integrator failure) and the highest free hand
    over the phase's steps."""

    t: jax.Array
    y: jax.Array
    which: jax.Array
    status: jax.Array
    clearance: jax.Array


def run_phase(model: Chain, free: bool, y0, t0, t_max, ea: EventArgs, integ: Integrator):
    """Integrate the pinned (free=False) or free phase from (t0, y0) to its first event."""
    conds, dirs = (FLIGHT_EVENTS, FLIGHT_DIRECTIONS) if free else (PINNED_EVENTS, PINNED_DIRECTIONS)
    event = diffrax.Event(conds, root_finder=event_root_finder(integ), direction=dirs)

    def height(t, y, args):
        return free_hand_height(args[1].kin, y, free, args[1].massive)

    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(steps=True, fn=height)]
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field(free, integ.mass_solve)),
        integ.solver,
        t0,
        t0 + t_max,
        None,
        y0,
        args=(model, ea),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=integ.rtol, atol=integ.atol),
        event=event,
        max_steps=integ.max_steps,
        adjoint=integ.adjoint,
        throw=False,
    )
    t_end, y_end = sol.ts[0][-1], sol.ys[0][-1]
    hs = sol.ys[1]
    clearance = jnp.max(jnp.where(jnp.isfinite(hs), hs, -jnp.inf))
    mask = jnp.stack(sol.event_mask)
    occurred = sol.result == diffrax.RESULTS.event_occurred
    which = jnp.where(occurred & jnp.any(mask), jnp.argmax(mask), -1)
    ok = occurred | (sol.result == diffrax.RESULTS.successful)
    status = jnp.where(occurred, 0, jnp.where(ok, 1, 2))
    return Phase(t_end, y_end, which, status, clearance)


# --- the catch -----------------------------------------------------------------------


def _rk4(f, y, dt):
    k1 = f(0.0, y, None)
    k2 = f(0.0, y + 0.5 * dt * k1, None)
    k3 = f(0.0, y + 0.5 * dt * k2, None)
    k4 = f(0.0, y + dt * k3, None)
    return y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def back_to_ceiling(model: Chain, kin: Kin, free: bool, t, y, mass_solve: str = "lapack"):
    """From a state whose swing hand rose through the ceiling (to h = delta), step back to
    where it crossed h = 0: Newton in the time step tau, each iterate one RK4 step back
    from `y` (tau <~ 1e-5 s for delta = 1e-9 m: RK4's error ~ (L tau)^5 is at rounding).

    Returns (t - tau, state there)."""
    f = model.materialized().vector_field(free, mass_solve)  # derived once, not per RK4 stage
    h0, vy0, _, _ = swing_hand(kin, y, free)
    tau0 = jnp.clip(h0 / jnp.maximum(vy0, 1e-30), 0.0, 1e-4)

    def body(_, carry):
        tau, yb = carry
        h, vy, _, _ = swing_hand(kin, yb, free)
        tau = jnp.clip(tau + h / jnp.maximum(vy, 1e-30), 0.0, 1e-4)
        return tau, _rk4(f, y, -tau)

    # the concave height is approached from above: Newton converges monotonically
    tau, yb = jax.lax.fori_loop(0, 12, body, (tau0, y))
    return t - tau, yb


def plastic_impulse(model: Chain, y, free: bool):
    """The place of the catch impulse: returns (state after the catch, energy lost).

    Today every catch keeps the velocities (a zero-speed catch changes none) and loses no
    energy; a catch with nonzero hand speed then just drops the hand's velocity at the
    hand swap.  The perfectly plastic catch of MODELS.md ("Perturbed motion":
    q+ = q- - M^-1 Jh^T (Jh M^-1 Jh^T)^-1 Jh q-) goes here.
    """
    return y, jnp.zeros(())


def swap_massive(model: Chain, theta, dtheta):
    """Hand swap S (relabel, no velocity change): support link i <-> its swing partner,
    each angle + pi, rates exchanged; the torso unchanged.  Angles wrapped to (-pi, pi]."""
    th, rt = theta, dtheta
    for a, b in swap_pairs(model):
        th = th.at[a].set(theta[b] + jnp.pi).at[b].set(theta[a] + jnp.pi)
        rt = rt.at[a].set(dtheta[b]).at[b].set(dtheta[a])
    return jnp.concatenate([wrap(th), rt])


def place_massless_arm(model: Chain, sh, v_sh, hold_rel, theta, dtheta):
    """A massless arm placed from the new hold (x = hold_rel, y = 0) to the shoulder `sh`:
    the new theta_1 and its rate from the shoulder velocity's tangential part; the other
    links carry over.  Returns (pinned state, radial speed of the shoulder)."""
    reach = model.arm_reach
    th1 = jnp.arctan2(sh[0] - hold_rel, -sh[1])  # u(th1) points hand -> shoulder
    e_t = jnp.stack([jnp.cos(th1), jnp.sin(th1)])
    u_r = jnp.stack([jnp.sin(th1), -jnp.cos(th1)])
    new_theta = theta.at[0].set(th1)
    new_rate = dtheta.at[0].set(jnp.dot(v_sh, e_t) / reach)
    return jnp.concatenate([wrap(new_theta), new_rate]), jnp.abs(jnp.dot(v_sh, u_r))


def catch_pinned_massless(model: Chain, y, sign):
    """Continuous contact, massless arm: at rest (dtheta_1 = 0) the new arm grabs the
    ceiling one arm length from the shoulder, ahead (direction `sign`).  Returns
    (new pinned state, new hold x relative to the old hold, catch speed)."""
    n = model.n
    sh, v_sh = model.shoulder(y)
    reach = model.arm_reach
    hold_rel = sh[0] + sign * jnp.sqrt(jnp.maximum(reach**2 - sh[1] ** 2, 0.0))
    y_new, speed = place_massless_arm(model, sh, v_sh, hold_rel, y[:n], y[n:])
    return y_new, hold_rel, speed


def catch_flight_massless(model: Chain, y):
    """Flight, massless arm: the arm is placed along the upward normal to the shoulder's
    velocity (no radial speed).  Returns (new pinned state, new hold x rel., speed)."""
    n = model.n
    sh, v_sh = y[:2], y[n + 2 : n + 4]
    normal = jnp.sign(v_sh[0]) * jnp.stack([-v_sh[1], v_sh[0]])
    normal = normal / jnp.sqrt(jnp.sum(v_sh**2) + 1e-300)
    hold_rel = sh[0] + model.arm_reach * normal[0]
    y_new, speed = place_massless_arm(model, sh, v_sh, hold_rel, y[2 : n + 2], y[n + 4 :])
    return y_new, hold_rel, speed


def catch_massive(model: Chain, kin: Kin, y, free: bool):
    """Massive hands: the swing hand grabs where it is.  Returns (new pinned state, new
    hold x relative to the old hold, catch speed, catch height)."""
    n = model.n
    h, _, vel, pos = swing_hand(kin, y, free)
    theta, dtheta = (y[2 : n + 2], y[n + 4 :]) if free else (y[:n], y[n:])
    return swap_massive(model, theta, dtheta), pos[0], jnp.sqrt(jnp.sum(vel**2)), h
