"""Pure stage functions of a whole stride: event conditions, one phase integrated to the
first of several events, the crossing back-located onto the ceiling, the catch (the
perfectly plastic impulse at the grabbing hand, `plastic_impulse`) and the hand swaps.

Everything here is a pure JAX function of arrays (no host round trips), so the stride
built from it (`jaxbrach.stride.machine`; `stride.map` compiles it) jits, vmaps and
differentiates.

States: pinned y = (theta, dtheta) (2n) with the support hand at the origin; free
y = (x, y, theta, dx, dy, dtheta) (2n + 4) with (x, y) the shoulder, in the frame of the hold
that was released (so world x = hold x + frame x).

Event arguments: every condition is called as `cond(t, y, args)` with
`args = (model, EventArgs)`; a disabled condition returns the constant 1.0, which never
changes sign, so one compiled phase serves every combination of enabled events.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._compat.clip_floor import diffeqsolve
from ..model import compliance as _compliance
from ..model.chain import Chain
from ..model.swap import swap_pairs, wrap
from .event_root import NewtonFromStepStart as NewtonFromStepStart
from .event_root import stride_event_root_finder
from .phases import Integrator, down_as_up, field, release_gap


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
    release: theta_rel (rad, > 0); release when rel_sign * theta_1 rises through
    theta_rel (rel_sign: the side of the release, +1/-1; the direction of travel `sign`
    unless the gait's rule fixes it: `StrideSettings.release_side`).
    delta: catch tolerance (m): a swing-hand peak within delta of the ceiling is a catch.
    cross, peak, trough, rest, rel, back, end, fall: which conditions are on (bools).
    Peak and trough are never on together, nor are back and end: each pair is one
    condition of the phase (`HAND_VY`, `SECTION`), its direction chosen by which is on.
    """

    kin: Kin
    massive: bool = eqx.field(static=True)
    sign: jax.Array
    rel_sign: jax.Array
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
# P_VY is a peak or a trough of the swing hand (whichever `EventArgs` has on), P_SECTION
# the swing back through the vertical (`back`) or the end-of-stride section (`end`).
P_CROSS, P_VY, P_REST, P_RELEASE, P_SECTION = range(5)
# ... and of the free flight.
F_CROSS, F_VY, F_NORMAL, F_FALL = range(4)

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


def _either(down, up, g):
    """One condition standing for two on the same value `g` that are never on together
    (diffrax's event root find evaluates every condition of a phase apart, each with its
    own interpolation of the step, so every condition costs program size): g's downward
    crossing (as `down_as_up` turns it) where `down` is on, its upward one where `up` is,
    off (never crossing) where neither is."""
    return jnp.where(down, down_as_up(g), _on(up, g))


def _hand_cross(free: bool):
    """The swing hand rose through the ceiling: h - delta, upwards (CROSS)."""

    def cond(t, y, args, **kwargs):
        _, ea = args
        if not ea.massive:
            return jnp.asarray(_OFF)
        h = swing_hand(ea.kin, y, free)[0]
        return _on(ea.cross, h - ea.delta)

    return cond


def _hand_vy(free: bool):
    """A peak (vy downwards; `peak` on) or a trough (vy upwards; `trough` on) of the swing
    hand's height, as one upward condition (`_either`)."""

    def cond(t, y, args, **kwargs):
        _, ea = args
        if not ea.massive:
            return jnp.asarray(_OFF)
        vy = swing_hand(ea.kin, y, free)[1]
        return _either(ea.peak, ea.trough, vy)

    return cond


def cond_rest(t, y, args, **kwargs):
    """sign * dtheta_1 (down): the shoulder of a massless arm at rest."""
    model, ea = args
    return _on(ea.rest, ea.sign * y[model.n])


def cond_release(t, y, args, **kwargs):
    """rel_sign * theta_1 - theta_rel (`release_gap`; up)."""
    model, ea = args
    return _on(ea.rel, release_gap(y, ea.release, ea.rel_sign))


def cond_section(t, y, args, **kwargs):
    """sign * sin(theta_1), one upward condition (`_either`): downwards where `back` is on
    (the swing came back through the vertical), upwards where `end` is (the end-of-stride
    section theta_1 = 0 mod 2 pi)."""
    model, ea = args
    g = ea.sign * jnp.sin(y[0])
    return _either(ea.back, ea.end, g)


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


PINNED_EVENTS = (_hand_cross(False), _hand_vy(False), cond_rest, cond_release, cond_section)
PINNED_DIRECTIONS = (True, True, False, True, True)
FLIGHT_EVENTS = (_hand_cross(True), _hand_vy(True), cond_normal, cond_fall)
FLIGHT_DIRECTIONS = (True, True, False, False)


# --- one phase ---------------------------------------------------------------------


class Phase(eqx.Module):
    """The end of one phase: time, state, which event (index; -1 none), diffrax result
    (0 event, 1 no event before t_max, 2 integrator failure), the highest free hand
    over the phase's steps, and the lowest and highest total energy at its steps (J; the
    verification's energy drift along the stride)."""

    t: jax.Array
    y: jax.Array
    which: jax.Array
    status: jax.Array
    clearance: jax.Array
    energy_lo: jax.Array
    energy_hi: jax.Array


def run_phase(model: Chain, free: bool, y0, t0, t_max, ea: EventArgs, integ: Integrator):
    """Integrate the pinned (free=False) or free phase from (t0, y0) to its first event
    (event times by `NewtonFromStepStart`)."""
    import diffrax  # (where traced: a process of stored programs does without, `phases`)

    conds, dirs = (FLIGHT_EVENTS, FLIGHT_DIRECTIONS) if free else (PINNED_EVENTS, PINNED_DIRECTIONS)
    event = diffrax.Event(conds, root_finder=stride_event_root_finder(integ), direction=dirs)

    def height_energy(t, y, args):
        h = free_hand_height(args[1].kin, y, free, args[1].massive)
        return jnp.stack([h, args[0].energy(y, free)])

    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(t1=True), diffrax.SubSaveAt(steps=True, fn=height_energy)]
    )
    sol = diffeqsolve(
        diffrax.ODETerm(field(free, integ.mass_solve)),
        integ.diffrax_solver(),
        t0,
        t0 + t_max,
        None,
        y0,
        args=(model, ea),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=integ.rtol, atol=integ.atol),
        event=event,
        max_steps=integ.max_steps,
        adjoint=integ.diffrax_adjoint(),
        throw=False,
    )
    t_end, y_end = sol.ts[0][-1], sol.ys[0][-1]
    hs, es = sol.ys[1][:, 0], jnp.append(sol.ys[1][:, 1], model.energy(y_end, free))
    clearance = jnp.max(jnp.where(jnp.isfinite(hs), hs, -jnp.inf))
    fin = jnp.isfinite(es)  # steps not taken are saved as inf
    e_lo, e_hi = jnp.min(jnp.where(fin, es, jnp.inf)), jnp.max(jnp.where(fin, es, -jnp.inf))
    mask = jnp.stack(sol.event_mask)
    occurred = sol.result == diffrax.RESULTS.event_occurred
    which = jnp.where(occurred & jnp.any(mask), jnp.argmax(mask), -1)
    ok = occurred | (sol.result == diffrax.RESULTS.successful)
    status = jnp.where(occurred, 0, jnp.where(ok, 1, 2))
    return Phase(t_end, y_end, which, status, clearance, e_lo, e_hi)


# --- the catch -----------------------------------------------------------------------


_RK4_STAGES = ((0.5, 0.5, 1.0), (2.0, 2.0, 1.0))  # k2..k4: offsets, weights


def _rk4(f, y, dt):
    """One classical RK4 step: k1 = f(y), k2 = f(y + dt/2 k1), k3 = f(y + dt/2 k2),
    k4 = f(y + dt k3), y + dt/6 (k1 + 2 k2 + 2 k3 + k4).  Stages 2-4 in a scan (one copy
    of the vector field in the program for three; the same operations in the same order)."""
    k1 = f(0.0, y, None)

    def stage(carry, c):
        k, acc = carry
        k = f(0.0, y + c[0] * dt * k, None)
        return (k, acc + c[1] * k), None

    stages = tuple(np.asarray(c, y.dtype) for c in _RK4_STAGES)  # (the state's dtype)
    (_, acc), _ = jax.lax.scan(stage, (k1, k1), stages)
    return y + dt / 6.0 * acc


BACK_SUBSTEPS = 16  # RK4 steps per step back onto the ceiling
BACK_TAU_MAX = 0.05  # s: the longest step back (from a peak above the catch band)


def _back(f, y, tau):
    dt = -tau / BACK_SUBSTEPS
    return jax.lax.fori_loop(0, BACK_SUBSTEPS, lambda _, z: _rk4(f, z, dt), y)


def back_to_ceiling(model: Chain, kin: Kin, free: bool, t, y, mass_solve: str = "lapack"):
    """From a state whose swing hand came up through the ceiling -- it rose to h = delta
    (the CROSS event) or peaked above delta within one integrator step (a PEAK above the
    catch band: the step's ends both lie below delta) -- step back to where it crossed
    h = 0: Newton in the time step tau (dh/dtau = -vy), each iterate BACK_SUBSTEPS RK4
    steps back from `y`, started from the local parabola h - vy tau + a tau^2 / 2 = 0 (a
    the hand's vertical acceleration).  RK4's error ~ (L tau / BACK_SUBSTEPS)^5 per step:
    at rounding for a CROSS (tau ~ delta / vy), ~1e-10 for the milliseconds back from a
    peak ~1e-4 m above the ceiling (a perturbed two-link gait at +1e-3 energy).

    Returns (t - tau, state there)."""
    f = model.materialized().vector_field(free, mass_solve)  # derived once, not per RK4 stage

    def vy_of(z):
        return swing_hand(kin, z, free)[1]

    h0, vy0, _, _ = swing_hand(kin, y, free)
    a0 = jax.jvp(vy_of, (y,), (f(0.0, y, None),))[1]
    h0 = jnp.maximum(h0, 0.0)
    root = jnp.sqrt(vy0**2 + 2.0 * jnp.maximum(-a0, 0.0) * h0)
    tau0 = jnp.clip(2.0 * h0 / jnp.maximum(vy0 + root, 1e-30), 0.0, BACK_TAU_MAX)

    def body(i, carry):  # 8 Newton steps, then (i = 8) the state at the last tau
        tau, _ = carry
        z = _back(f, y, tau)
        h, vy, _, _ = swing_hand(kin, z, free)
        step = jnp.clip(tau + h / jnp.maximum(vy, 1e-30), 0.0, BACK_TAU_MAX)
        return jnp.where(i < 8, step, tau), z

    # one copy of the RK4 steps back in the program, not two (the loop's and the last)
    tau, z = jax.lax.fori_loop(0, 9, body, (tau0, y))
    return t - tau, z


def hand_jacobian(kin: Kin, y, free: bool):
    """Jh (2 x nq): the swing hand's velocity as a linear map of the generalised velocities
    (pinned: the rates; free: (dx, dy, rates)), by `jax.jacfwd` of `swing_hand`'s velocity
    with respect to them (exact: that velocity is linear in them)."""
    nq = y.shape[0] // 2
    q = y[:nq]
    return jax.jacfwd(lambda dq: swing_hand(kin, jnp.concatenate([q, dq]), free)[2])(y[nq:])


def radial_jacobian(model: Chain, y_free, hold_rel):
    """Massless arm: the 1 x (n + 2) row Jh in free-flight coordinates that gives the
    shoulder's velocity along the new arm (unit vector hold -> shoulder, the arm direction
    `place_massless_arm` uses), so that the plastic catch removes exactly that component."""
    th1 = jnp.arctan2(y_free[0] - hold_rel, -y_free[1])
    u_r = jnp.stack([jnp.sin(th1), -jnp.cos(th1)])
    return jnp.concatenate([u_r, jnp.zeros(model.n, u_r.dtype)])[None, :]


def _inverse_mass_times(model: Chain, q, free: bool, F):
    """M^-1 F for the columns of F (nq x k), M the kinetic-energy metric of the pinned or free
    chain: with compliant joints M + J D^T D, applied in the null-space form that is exact
    for every compliance, c = 0 (locked: the joint's relative rate is left unchanged)
    included (`compliance.compliant_accelerations`)."""
    M = model.mass_matrix(q, free)
    if model.structure.compliant_joint is None:
        return jnp.linalg.solve(M, F)
    cols = [_compliance.compliant_accelerations(model, M, F[:, j], free) for j in range(F.shape[1])]
    return jnp.stack(cols, axis=1)


def plastic_impulse(model: Chain, y, free: bool, jh):
    """The perfectly plastic catch (e = 0; docs/physics.md, "Plastic catches"): an impulse Jh^T lam
    at the grabbing point brings its velocity Jh dq to zero.  Returns (state after the
    impulse, energy lost):

        dq+ = dq- - M^-1 Jh^T (Jh M^-1 Jh^T)^-1 Jh dq-,
        lost = 1/2 (Jh dq-)^T (Jh M^-1 Jh^T)^-1 (Jh dq-) >= 0,

    M = `model.mass_matrix(q, free)`: the free chain's in flight, the pinned chain's while
    the other hand still holds (it lets go at the catch: the hand swap that follows).  `jh`
    (k x nq): `hand_jacobian` (massive hands, k = 2) or `radial_jacobian` (massless arms,
    k = 1, free coordinates).  Positions are unchanged; a zero-speed catch (Jh dq- = 0)
    changes nothing and loses 0.  Pure JAX: jit, vmap and jacfwd go through."""
    model = model.materialized()
    nq = y.shape[0] // 2
    q, dq = y[:nq], y[nq:]
    minv_jt = _inverse_mass_times(model, q, free, jh.T)  # nq x k
    w = jh @ minv_jt  # k x k, symmetric positive definite
    v = jh @ dq
    lam = jnp.linalg.solve(0.5 * (w + w.T), v)
    lost = jnp.maximum(0.5 * jnp.dot(v, lam), 0.0)
    return jnp.concatenate([q, dq - minv_jt @ lam]), lost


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


def _rest_hold(model: Chain, sh, sign):
    """Continuous contact: the new hold one arm length from the shoulder, ahead."""
    return sh[0] + sign * jnp.sqrt(jnp.maximum(model.arm_reach**2 - sh[1] ** 2, 0.0))


def _normal_hold(model: Chain, sh, v_sh):
    """Flight: the new hold one arm length along the upward normal to the velocity."""
    normal = jnp.sign(v_sh[0]) * jnp.stack([-v_sh[1], v_sh[0]])
    normal = normal / jnp.sqrt(jnp.sum(v_sh**2) + 1e-300)
    return sh[0] + model.arm_reach * normal[0]


def catch_massless(model: Chain, y, free: bool, sign):
    """A massless arm grabs: the new hold (continuous contact, `free` False: when the
    shoulder is at rest, one arm length ahead, direction `sign`; flight: along the upward
    normal to the shoulder's velocity), the plastic impulse along the new arm
    (`radial_jacobian`, in free-flight coordinates: the old arm lets go), then the arm
    placed from the post-impact shoulder velocity.  Under these rules the radial speed is
    ~0 (collisionless); the impulse handles any other placement too.

    Returns (new pinned state, new hold x relative to the old hold, radial speed before
    the impulse, energy lost, free state after the impulse)."""
    n = model.n
    yf = y if free else model.release(y)
    sh, v_sh = yf[:2], yf[n + 2 : n + 4]
    hold_rel = _normal_hold(model, sh, v_sh) if free else _rest_hold(model, sh, sign)
    jh = radial_jacobian(model, yf, hold_rel)
    speed = jnp.abs(jh @ yf[n + 2 :])[0]
    yf, lost = plastic_impulse(model, yf, True, jh)
    y_new, _ = place_massless_arm(
        model, yf[:2], yf[n + 2 : n + 4], hold_rel, yf[2 : n + 2], yf[n + 4 :]
    )
    return y_new, hold_rel, speed, lost, yf


def catch_pinned_massless(model: Chain, y, sign):
    """Continuous contact, massless arm (`catch_massless`).  Returns (new pinned state, new
    hold x relative to the old hold, catch speed)."""
    return catch_massless(model, y, False, sign)[:3]


def catch_flight_massless(model: Chain, y):
    """Flight, massless arm (`catch_massless`).  Returns (new pinned state, new hold x
    relative to the old hold, catch speed)."""
    return catch_massless(model, y, True, 1.0)[:3]


def catch_massive(model: Chain, kin: Kin, y, free: bool):
    """Massive hands: the swing hand grabs where it is.  Returns (new pinned state, new
    hold x relative to the old hold, catch speed, catch height)."""
    n = model.n
    h, _, vel, pos = swing_hand(kin, y, free)
    theta, dtheta = (y[2 : n + 2], y[n + 4 :]) if free else (y[:n], y[n:])
    return swap_massive(model, theta, dtheta), pos[0], jnp.sqrt(jnp.sum(vel**2)), h


def catch_massive_plastic(model: Chain, kin: Kin, y, free: bool):
    """Massive hands, the perfectly plastic catch: the impulse at the swing hand
    (`plastic_impulse` with `hand_jacobian`; pinned: the support hand still holds while it
    acts, then lets go), then the hand swap (`catch_massive`).  Returns (new pinned state,
    new hold x relative to the old hold, hand speed before the impulse, catch height,
    energy lost, state after the impulse)."""
    _, hold_rel, speed, h = catch_massive(model, kin, y, free)
    y_post, lost = plastic_impulse(model, y, free, hand_jacobian(kin, y, free))
    return catch_massive(model, kin, y_post, free)[0], hold_rel, speed, h, lost, y_post
