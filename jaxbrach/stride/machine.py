"""One stride as a state machine of phases: state -> next state, with the catch located
(uncompiled: `stride.map` compiles it, alone or over a batch).

A stride starts on the section Sigma = {theta_1 = 0 (mod 2 pi), s * dtheta_1 > 0} with the
support hand at the hold x = `hold` (a gait's start: all angles 0, its rates; s = sign of
theta_1's rate) and runs as a small state machine of phases, each one diffrax solve to the
first of several events (`jaxbrach.hybrid.stages`):

    SWING  (pinned, old hold)  -> catch: CATCH; release (ricochet): FLIGHT;
                                  miss: AGAIN
    FLIGHT (free)              -> catch: CATCH; fall: the stride ends, fell
    AGAIN  (pinned, old hold)  -> catch: CATCH; section: the stride ends, missed
    CATCH  (plastic impulse,   -> ON (pinned, new hold) -> section: the stride ends
            hand swap)

The stride ends at the next crossing of Sigma after the catch (theta_1 = 0 mod 2 pi,
crossed in the direction s; event `sign * sin(theta_1)` upwards).  For the symmetric gait
the second half of the stride is the first half mirrored and time-reversed in the new
hand's labels, so it ends exactly where the gait started (all angles 0, the same rates),
one stride length further on: the map returns the gait's start state, translated.

Catch events.
  Massive hands (two-, three-, five-link): the gait's catch is tangential (the hand peaks
  at the ceiling with zero velocity; numerically at about +-1e-12 m), so a plain crossing
  of y = 0 is ill-posed.  With a catch tolerance delta (1e-9 m) two conditions run together:
  CROSS, hand height - delta upwards (the hand rose through the ceiling: it is caught where
  it crossed y = 0, located by stepping back, `stages.back_to_ceiling`), and PEAK, the
  hand's vertical velocity downwards: a peak within delta of the ceiling is a catch at the
  peak; a higher one rose through the ceiling and peaked within one integrator step (CROSS
  sees only the signs at the step's ends): it is caught where it crossed y = 0, stepped
  back like a CROSS (event times: `event_root.NewtonFromStepStart`); a lower one is passed by
  (the phase restarts there with PEAK off until the next TROUGH, vy upwards, turns it back
  on: a zero of vy at the restart must not fire again).
  (Gating the peak condition by the height instead does not work: diffrax sees only the
  signs at step ends, which lie outside the delta band around a tangential peak.)
  While a hand holds (SWING) a swing that comes back through the vertical
  (sign * sin(theta_1) downwards) without a catch or a release is a miss: the support hand
  still holds, and AGAIN goes on, the catch still armed, to the next section (a later
  swing may catch; the stride is reported missed, its hold unchanged).  In FLIGHT the
  shoulder sinking to one arm length below the ceiling (no hold within reach), or no
  catch within t_max, is a fall.  In ON the catch is disarmed (the new swing hand has just
  let go).
  PEAK and TROUGH are never on together, nor the swing back and the section: each pair is
  one condition of the phase (`stages.P_VY`, `stages.P_SECTION`; `stages.down_as_up`),
  since diffrax's event root find costs program size per condition.
  Massless arms (point mass, rigid body; docs/physics.md, "Massless arms"): in continuous
  contact the new arm grabs when dtheta_1 = 0 (the shoulder at rest), in flight when the
  ceiling is one arm length from the shoulder along the upward normal to the shoulder's
  velocity; the arm is placed there (no radial speed: collisionless, and smooth in the
  state: `jax.jacfwd` of the map works, with `diffrax.ForwardMode`).

Every catch is perfectly plastic (`stages.plastic_impulse`; docs/physics.md, "Plastic
catches"): the impulse at the
grabbing hand (massless arms: along the new arm, at the shoulder) zeroes its velocity, the
energy lost is reported, and the hands swap with the grabbing hand at rest.  The gaits'
catches are at zero speed (nothing changes); a perturbed motion that reaches the ceiling
with speed loses energy there.

Failures are result codes (`STATUS_NAMES`), never NaNs: a failed stride returns its
input state with the code set.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..gait.symmetry import wrap
from ..hybrid import stages as st
from ..hybrid.phases import Integrator
from ..hybrid.results import RESULT_NAMES, code
from ..infra.arrays import host_array
from ..model.chain import Chain

SWING, FLIGHT, AGAIN, ON, DONE = range(5)
# Stride statuses: values of RESULTS (the vocabulary of solve and search), names by value.
STATUS_OK, STATUS_NO_EVENT, STATUS_FAILED, STATUS_NONFINITE, STATUS_PHASES = map(
    code, ("successful", "event_not_reached", "integrator_failed", "not_finite", "too_many_phases")
)
STATUS_NAMES = RESULT_NAMES
MAX_PHASES = 32  # SWING, FLIGHT or AGAIN, ON, plus two per low hand peak passed by


class StrideSettings(eqx.Module):
    """Numbers of the stride map, as arrays (one compiled program serves them all).

    delta: catch tolerance (m).  t_max: longest phase (s) before its event counts as not
    reached (in flight: a fall).  release_side: where a ricochet releases, 0 (default):
    at sign * theta_1 = theta_rel, on the side the stride travels to (sign: theta_1's rate
    at the start); +1: at theta_1 = +theta_rel whatever the direction, the shooting
    problem's fixed-angle rule (`gait.shooting`: the roots it finds with theta_1's rate
    < 0 release there; the verification simulates them so); -1: at theta_1 = -theta_rel.
    """

    delta: jax.Array = eqx.field(default=1e-9, converter=host_array)
    t_max: jax.Array = eqx.field(default=4.0, converter=host_array)
    release_side: jax.Array = eqx.field(default=0.0, converter=host_array)


class StrideResult(eqx.Module):
    """One stride (arrays; leading batch axes under vmap).

    y, hold: the state at the end of the stride (pinned, on the new hold) and that hold's
        x; the input state where the stride failed or fell.
    energy: total energy at the end (J); energy_start: at the start; energy_lost: lost in
        the perfectly plastic catch (`stages.plastic_impulse`: >= 0, ~0 for a zero-speed
        catch; so energy = energy_start - energy_lost up to the integration error);
        energy_jump: energy change of the hand swap itself (new pinned state minus the
        state just after the impulse): ~0 for every catch (the grabbing hand is at rest
        when the hands swap), a check of the impulse.
    catch_speed (m/s, the grabbing hand's speed; massless arms: the shoulder's radial
        speed), catch_time (s from the stride's start), catch_height (m): NaN where no
        catch happened (`caught` False).
    stride_length (m, hold advance; 0 for a miss), stride_time (s), periodicity_error
        (max-abs distance of the end state from the start state, angles mod 2 pi; inf
        where the stride fell or failed), clearance (m, highest free hand over the
        stride; massless arms: 0, their hands only touch the holds).
    energy_drift: J, the largest |E - (energy_start - energy lost so far)| at the
        integrator's steps along the stride (the verification's energy conservation).
    caught, missed, fell: bools; status: `STATUS_NAMES` index; phases: how many phases
        (diffrax solves) the stride took.
    """

    y: jax.Array
    hold: jax.Array
    energy: jax.Array
    energy_start: jax.Array
    energy_lost: jax.Array
    energy_jump: jax.Array
    catch_speed: jax.Array
    catch_time: jax.Array
    catch_height: jax.Array
    stride_length: jax.Array
    stride_time: jax.Array
    periodicity_error: jax.Array
    clearance: jax.Array
    energy_drift: jax.Array
    caught: jax.Array
    missed: jax.Array
    fell: jax.Array
    status: jax.Array
    phases: jax.Array


class _Carry(eqx.Module):
    mode: jax.Array
    count: jax.Array
    t: jax.Array
    y_pin: jax.Array
    y_free: jax.Array
    hold_rel: jax.Array  # the new hold, relative to the old one
    catch_time: jax.Array
    catch_speed: jax.Array
    catch_height: jax.Array
    energy_lost: jax.Array
    energy_jump: jax.Array
    energy_end: jax.Array
    clearance: jax.Array
    energy_start: jax.Array
    energy_drift: jax.Array
    caught: jax.Array
    missed: jax.Array
    fell: jax.Array
    status: jax.Array
    armed: jax.Array  # the swing-hand peak event is on (off from a low peak to a trough)


def _after_catch(c: _Carry, model, t, y, free: bool, back, ea, integ):
    """Carry after a catch at (t, y) (`back`: the hand is above the ceiling, step back to
    where it crossed y = 0): the plastic impulse, the hand swap, then ON."""
    f64 = jnp.float64
    if model.has_swing_arm:
        t, y = jax.lax.cond(
            back,
            lambda t, y: st.back_to_ceiling(model, ea.kin, free, t, y, integ.mass_solve),
            lambda t, y: (t, y),
            t,
            y,
        )  # only where needed (under vmap both run, selected)
        y_new, hold_rel, speed, height, lost, y_post = st.catch_massive_plastic(
            model, ea.kin, y, free
        )
        free_post = free
    else:
        y_new, hold_rel, speed, lost, y_post = st.catch_massless(model, y, free, ea.sign)
        height, free_post = jnp.zeros((), f64), True  # the impulse acts in free coordinates
    jump = model.energy(y_new) - model.energy(y_post, free_post)
    return eqx.tree_at(
        lambda k: (
            k.mode,
            k.t,
            k.y_pin,
            k.hold_rel,
            k.catch_time,
            k.catch_speed,
            k.catch_height,
            k.energy_lost,
            k.energy_jump,
            k.caught,
        ),
        c,
        (
            jnp.asarray(ON),
            t,
            y_new,
            hold_rel,
            t,
            speed,
            height,
            lost,
            jump,
            jnp.asarray(True),
        ),
    )


def _event_args(model, kin, c: _Carry, sign, ricochet, release, s: StrideSettings):
    mode = c.mode
    massive = model.has_swing_arm
    swing, again, flight = mode == SWING, mode == AGAIN, mode == FLIGHT
    hand = (swing | again | flight) if massive else jnp.asarray(False)
    rel_sign = jnp.where(s.release_side == 0, sign, jnp.sign(s.release_side))
    # a release on the side the stride comes from: the swing first comes back through the
    # vertical (part of the gait, not a miss)
    behind = ricochet & (rel_sign != sign)
    return st.EventArgs(
        kin=kin,
        massive=massive,
        sign=sign,
        rel_sign=rel_sign,
        release=release,
        delta=s.delta,
        cross=hand if massive else flight,  # massless: the normal-distance catch in flight
        peak=hand & c.armed,
        trough=hand & ~c.armed,
        rest=jnp.asarray(False) if massive else swing,
        rel=swing & ricochet,
        back=swing & massive & ~behind,
        end=again | (mode == ON),
        fall=flight,
    )


def _restart(c: _Carry, t, y, free: bool, armed: bool) -> _Carry:
    """Go on in the same mode from (t, y): a peak below the ceiling disarms the peak
    event until the next trough (else it would fire again at once), a trough re-arms it."""
    return eqx.tree_at(
        lambda k: (k.t, k.y_free if free else k.y_pin, k.armed), c, (t, y, jnp.asarray(armed))
    )


def _peak_band(model, ea, y, free: bool):
    """(high, over) of a swing-hand peak: high, at or above -delta (a catch); over, above
    +delta: the hand rose through the ceiling and peaked within one integrator step (the
    CROSS event saw no sign change at the step's ends), so it is caught where it crossed
    y = 0 (`stages.back_to_ceiling`), not at the peak."""
    if not model.has_swing_arm:
        return jnp.asarray(False), jnp.asarray(False)
    h = st.swing_hand(ea.kin, y, free)[0]
    return h >= -ea.delta, h > ea.delta


def _track(c: _Carry, ph) -> _Carry:
    """The clearance and the energy drift, updated by one phase's steps (the energy due:
    the start's, less what the plastic catch took)."""
    due = c.energy_start - c.energy_lost
    dev = jnp.maximum(jnp.abs(ph.energy_hi - due), jnp.abs(ph.energy_lo - due))
    dev = jnp.where(jnp.isfinite(dev), dev, 0.0)  # a phase without steps (failed: coded)
    return eqx.tree_at(
        lambda k: (k.clearance, k.energy_drift),
        c,
        (jnp.maximum(c.clearance, ph.clearance), jnp.maximum(c.energy_drift, dev)),
    )


def _swing_hand(model, c: _Carry, ea, ph, free: bool, events, otherwise, integ) -> _Carry:
    """The carry after a phase `ph` that ended at one of its swing-hand events, else
    `otherwise`.  `events`: the phase's indices of CROSS (the hand rose through the
    ceiling), VY (a peak or a trough of its height, whichever `ea` has on) and the other
    catch (pinned: REST, flight: NORMAL).  A catch at CROSS, at a peak at the ceiling
    (`_peak_band`) or at the other catch; at a peak below it, on in the same mode with
    the peak event disarmed; at a trough, re-armed."""
    cross, vy, grab = events
    w = ph.which
    peak, trough = (w == vy) & ea.peak, (w == vy) & ea.trough
    high, over = _peak_band(model, ea, ph.y, free)
    catch = (w == cross) | (peak & high) | (w == grab)
    back = (w == cross) | (peak & over)
    caught = _after_catch(c, model, ph.t, ph.y, free, back, ea, integ)
    out = _select(peak & ~high, _restart(c, ph.t, ph.y, free, False), otherwise)
    out = _select(trough, _restart(c, ph.t, ph.y, free, True), out)
    return _select(catch, caught, out)


def _pinned_step(model, c: _Carry, ea, s: StrideSettings, integ: Integrator) -> _Carry:
    ph = st.run_phase(model, False, c.y_pin, c.t, s.t_max, ea, integ)
    c = _track(c, ph)
    w = ph.which
    released = eqx.tree_at(
        lambda k: (k.mode, k.t, k.y_free, k.armed),
        c,
        (jnp.asarray(FLIGHT), ph.t, model.release(ph.y), jnp.asarray(True)),
    )
    again = eqx.tree_at(
        lambda k: (k.mode, k.t, k.y_pin, k.missed),
        c,
        (jnp.asarray(AGAIN), ph.t, ph.y, jnp.asarray(True)),
    )
    ended = eqx.tree_at(
        lambda k: (k.mode, k.t, k.y_pin, k.energy_end),
        c,
        (jnp.asarray(DONE), ph.t, ph.y, model.energy(ph.y)),
    )
    failed = eqx.tree_at(lambda k: (k.mode, k.status), c, (jnp.asarray(DONE), _phase_code(ph)))
    section = w == st.P_SECTION
    out = _select(section & ea.end, ended, failed)
    out = _select(section & ea.back, again, out)
    out = _select(w == st.P_RELEASE, released, out)
    out = _swing_hand(model, c, ea, ph, False, (st.P_CROSS, st.P_VY, st.P_REST), out, integ)
    return _select(ph.status == 0, out, failed)


def _phase_code(ph):
    """The stride status of a phase that ended without an event (stages: 1 no event, 2 the
    integrator failed)."""
    return jnp.where(ph.status == 1, STATUS_NO_EVENT, STATUS_FAILED)


def _flight_step(model, c: _Carry, ea, s: StrideSettings, integ: Integrator) -> _Carry:
    ph = st.run_phase(model, True, c.y_free, c.t, s.t_max, ea, integ)
    c = _track(c, ph)
    # FALL (no hold within reach), or no catch within t_max: a fall, not a failure
    fell = eqx.tree_at(
        lambda k: (k.mode, k.t, k.fell, k.energy_end),
        c,
        (jnp.asarray(DONE), ph.t, jnp.asarray(True), model.energy(ph.y, True)),
    )
    failed = eqx.tree_at(lambda k: (k.mode, k.status), c, (jnp.asarray(DONE), _phase_code(ph)))
    out = _swing_hand(model, c, ea, ph, True, (st.F_CROSS, st.F_VY, st.F_NORMAL), fell, integ)
    return _select(ph.status == 2, failed, out)


def _select(pred, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(pred, x, y), a, b)


def stride(
    model: Chain, y, hold, ricochet, release, settings: StrideSettings, integ: Integrator
) -> StrideResult:
    """One stride from the pinned state `y` on the hold at x = `hold` (uncompiled; see
    `stride_map`).  `ricochet` (bool) and `release` (theta_rel, rad) are arrays."""
    f64 = jnp.float64
    n = model.n
    y = jnp.asarray(y, f64)
    sign = jnp.where(y[n] < 0, -1.0, 1.0)
    zero = jnp.zeros((), f64)
    c0 = _Carry(
        mode=jnp.asarray(SWING),
        count=jnp.asarray(0),
        t=zero,
        y_pin=y,
        y_free=jnp.zeros(2 * n + 4, f64),
        hold_rel=zero,
        catch_time=jnp.asarray(jnp.nan),
        catch_speed=jnp.asarray(jnp.nan),
        catch_height=jnp.asarray(jnp.nan),
        energy_lost=zero,
        energy_jump=zero,
        energy_end=zero,
        clearance=jnp.asarray(-jnp.inf),
        energy_start=model.energy(y),
        energy_drift=zero,
        caught=jnp.asarray(False),
        missed=jnp.asarray(False),
        fell=jnp.asarray(False),
        status=jnp.asarray(STATUS_OK),
        armed=jnp.asarray(True),
    )

    kin = st.Kin.of(model)

    def body(c: _Carry) -> _Carry:
        ea = _event_args(model, kin, c, sign, ricochet, release, settings)
        new = jax.lax.cond(
            c.mode == FLIGHT,
            lambda k: _flight_step(model, k, ea, settings, integ),
            lambda k: _pinned_step(model, k, ea, settings, integ),
            c,
        )
        new = eqx.tree_at(lambda k: k.count, new, c.count + 1)
        return _select(c.mode == DONE, c, new)

    c = jax.lax.while_loop(lambda k: (k.mode != DONE) & (k.count < MAX_PHASES), body, c0)
    return _result(model, y, hold, c)


def _result(model: Chain, y0, hold, c: _Carry) -> StrideResult:
    n = model.n
    status = jnp.where((c.mode != DONE) & (c.status == STATUS_OK), STATUS_PHASES, c.status)
    ok = (status == STATUS_OK) & ~c.fell
    y_end = jnp.where(ok, c.y_pin, y0)
    new_hold = hold + jnp.where(ok & c.caught, c.hold_rel, 0.0)
    d = jnp.concatenate([wrap(y_end[:n] - y0[:n]), y_end[n:] - y0[n:]])
    energy = jnp.where(ok, model.energy(y_end), c.energy_end)
    out = StrideResult(
        y=y_end,
        hold=new_hold,
        energy=energy,
        energy_start=c.energy_start,
        energy_lost=c.energy_lost,
        energy_jump=c.energy_jump,
        catch_speed=c.catch_speed,
        catch_time=c.catch_time,
        catch_height=c.catch_height,
        stride_length=new_hold - hold,
        stride_time=c.t,
        periodicity_error=jnp.where(ok, jnp.max(jnp.abs(d)), jnp.inf),
        clearance=jnp.where(model.has_swing_arm, c.clearance, 0.0),
        energy_drift=c.energy_drift,
        caught=c.caught & ok,
        missed=c.missed,
        fell=c.fell,
        status=status,
        phases=c.count,
    )
    finite = jnp.all(jnp.isfinite(out.y)) & jnp.isfinite(out.energy) & jnp.isfinite(out.hold)
    bad = ~finite & (status == STATUS_OK)
    return eqx.tree_at(
        lambda r: (r.y, r.hold, r.status),
        out,
        (
            jnp.where(bad, y0, out.y),
            jnp.where(bad, hold, out.hold),
            jnp.where(bad, STATUS_NONFINITE, status),
        ),
    )
