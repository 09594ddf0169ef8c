"""Gait descriptors: what a simulated stride looks like, in physical units.

`gait_descriptors(model, gait, rec)` measures one stride of a `StrideRecord` (the first: from
the mid-swing state at the first handhold to the next mid-swing state, one handhold on).  The
record must carry the link angles and rates (`simulate_strides` records them).  Everything is
a plain float, int, bool, list or None (JSON-ready); None where the model lacks the part
(no elbow in the two-link model, no swing hand in the massless-arm models).

Conventions (docs/physics.md, "Coordinates"): link angles are absolute, from the downward
vertical, counter-clockwise positive; support-side links point towards the shoulder,
swing-side links away from it.  The descriptors are measured *along the direction of
travel* (the sign of the stride length), so a gait and its mirror image (all rates
negated: the same gait travelling the other way) have the same descriptors, apart from
`stride_length` and `direction`.

The swing hand's path uses the gait's symmetry: the hand that catches the next handhold at
the catch time t_c let go of the previous one at -t_c (it is free over [-t_c, t_c]), and
its path before mid-swing is the mirror image of its path after it.  Measured in the frame
of the support handhold, with x along the direction of travel: it leaves x = -D, hangs
below the support hand at mid-swing (x = 0) and catches at x = D (D the stride length).
"""

from __future__ import annotations

import math

import numpy as np

from ..gait.gaits import Gait
from ..gait.symmetry import swap_pairs
from ..model.chain import Chain
from ..stride.reconstruct import FLIGHT, StrideRecord

FORWARD_MIN_STRIDE = 1e-3  # m: a stride this short or shorter is no progress
FLIP_SLACK = 1e-9  # rad: round-off allowed when counting whole turns (rotation / 2 pi)
REACH_TOL = 0.01  # of the stride: backward hand travel allowed in "reaches forward"


def motion(stride_length: float | None) -> tuple[bool, str]:
    """(progress, direction) of a stride length (m): progress when |stride| >
    FORWARD_MIN_STRIDE; direction "forward" (towards +x), "backward" or "none"."""
    if stride_length is None or not np.isfinite(stride_length):
        return False, "none"
    if abs(stride_length) <= FORWARD_MIN_STRIDE:
        return False, "none"
    return True, "forward" if stride_length > 0 else "backward"


def _phases(rec: StrideRecord, gait: Gait) -> list[slice]:
    """The sample ranges of the first stride's phases: [pinned, (flight,) pinned after the
    catch], each with the same number of samples."""
    n0 = int(np.sum(rec.stride == 0))
    per = 3 if gait.ricochet else 2
    if n0 % per or (gait.ricochet and not np.any(rec.phase[:n0] == FLIGHT)):
        raise ValueError(f"the record's first stride does not split into {per} phases")
    m = n0 // per
    return [slice(i * m, (i + 1) * m) for i in range(per)]


def _continue_from(x: np.ndarray, target: float) -> np.ndarray:
    """x shifted by a whole number of turns so that it starts as close to `target` as
    possible (angles after the catch are stored wrapped)."""
    return x + 2 * np.pi * np.round((target - x[0]) / (2 * np.pi))


def _timing(model: Chain, gait: Gait, rec: StrideRecord) -> dict:
    """Period, stride, speed, flight and energy."""
    D = float(rec.stride_length)
    period = float(rec.stride_period)
    flight = float(rec.t_catch - rec.t_release) if gait.ricochet else 0.0
    rates0 = np.asarray(rec.rates[0], float)
    ke = float(0.5 * rates0 @ model.mass_matrix_mid_swing() @ rates0)
    mass = float(model.total_mass)
    progress, direction = motion(D)
    return {
        "period": period,
        "stride_length": D,
        "progress": progress,
        "direction": direction,
        "speed": abs(D) / period if period > 0 else math.nan,
        "flight_time": flight,
        "flight_fraction": flight / period if period > 0 else math.nan,
        "energy": float(rec.energy0),
        "kinetic_energy_mid_swing": ke,
        "mass": mass,
        "specific_kinetic_energy": ke / mass,
        "arm_reach": float(model.arm_reach),
        "g": float(model.g),
    }


def _link_sweeps(model: Chain, ang: np.ndarray, ph: list[slice]) -> np.ndarray:
    """How far each physical link's direction (pointing away from the shoulder; the torso's
    own) turns over the stride, max - min (rad), links labelled as at the stride's start.
    The hand swap relabels support link a as its swing partner b and vice versa, each
    reversed (angle + pi): the direction itself is continuous through the catch."""
    sign_flip = np.zeros(model.n)
    sign_flip[: model.n_arm] = np.pi  # support links point towards the shoulder
    partner = list(range(model.n))
    for a, b in swap_pairs(model):
        partner[a], partner[b] = b, a
    out = np.zeros(model.n)
    for j in range(model.n):
        before = [ang[p, j] + sign_flip[j] for p in ph[:-1]]
        after = ang[ph[-1], partner[j]] + sign_flip[partner[j]]
        x = _across_catch(before, after, before[-1][-1])
        out[j] = np.max(x) - np.min(x)
    return out


def _link_angles(model: Chain, gait: Gait, rec: StrideRecord, ph: list[slice]) -> dict:
    """Peak rates, each link's sweep, over-the-top swings on the support hand, the body's
    rotation in flight, and reversals of the support link's swing."""
    ang, rate = np.asarray(rec.angles), np.asarray(rec.rates)
    stride = slice(0, ph[-1].stop)
    peak = np.max(np.abs(rate[stride]), axis=0)
    sweep = _link_sweeps(model, ang, ph)
    # over the top: a holding arm's link passes its upward vertical (the body swings over
    # the handhold) in a pinned phase (the first and the last)
    over = any(np.max(np.abs(ang[p, : model.n_arm])) > np.pi + FLIP_SLACK for p in (ph[0], ph[-1]))
    r1 = rate[ph[0], 0]
    reversals = int(np.sum(np.sign(r1[1:]) != np.sign(r1[:-1])))
    if not gait.ricochet:  # the section is the crossing-th zero of the support rate
        reversals = max(reversals, gait.crossing)
    rotation, flips = None, 0
    if gait.ricochet:
        ref = model.torso_index() if model.has_torso else 0
        fl = ang[ph[1], ref]
        rotation = abs(float(fl[-1] - fl[0]))
        flips = int(np.floor((rotation + FLIP_SLACK) / (2 * np.pi)))
    windmill = bool(np.max(sweep) >= 2 * np.pi - FLIP_SLACK)
    return {
        "peak_rates": [float(v) for v in peak],
        "peak_rate": float(np.max(peak)),
        "link_sweep_deg": [math.degrees(float(v)) for v in sweep],
        "link_sweep_max_deg": math.degrees(float(np.max(sweep))),
        "over_the_top": bool(over),
        "turns_over": bool(over or windmill or flips > 0),
        "flight_rotation_deg": None if rotation is None else math.degrees(rotation),
        "flips": flips,
        "support_reversals": reversals,
    }


def _across_catch(before: list[np.ndarray], after: np.ndarray, at_catch: float) -> np.ndarray:
    """One relative angle over the stride: its samples before the catch (continuous through
    release) and after it, the latter continued from `at_catch`, the value the hand swap
    gives it (angles after the catch are stored wrapped)."""
    return np.concatenate([*before, _continue_from(after, at_catch)])


def _range_deg(x: np.ndarray) -> list[float]:
    return [math.degrees(float(np.min(x))), math.degrees(float(np.max(x)))]


def _elbows(model: Chain, ang: np.ndarray, ph: list[slice]) -> dict[str, np.ndarray]:
    """Each arm joint's bend over the stride, by role ("support elbow", "swing elbow"): the
    angle from the upper (shoulder-side) link's direction to the lower one's, 0 straight.
    The hand swap exchanges the roles: the support joint after the catch is the swing
    joint before it, with the same bend."""
    k, out = model.n_arm, {}
    names = model.joint_names[:-1]  # from the shoulder outward, the hand left out
    for a, name in enumerate(names):
        i = k - 2 - a  # support joint i (links i, i + 1) is the partner of swing joint a
        sup = [ang[p, i] - ang[p, i + 1] for p in ph]
        swi = [ang[p, k + a + 1] - ang[p, k + a] for p in ph]
        out["support " + name] = _across_catch(sup[:-1], sup[-1], swi[-2][-1])
        out["swing " + name] = _across_catch(swi[:-1], swi[-1], sup[-2][-1])
    return out


def _joint_angles(model: Chain, rec: StrideRecord, ph: list[slice]) -> dict:
    """Ranges of the relative angles: each elbow's bend, the shoulder angle between the
    arms, the torso's swing."""
    ang = np.asarray(rec.angles)
    k, ranges = model.n_arm, {}
    out = {"elbow_bend_max_deg": None, "shoulder_angle_max_deg": None, "torso_swing_max_deg": None}
    if model.has_swing_arm:
        elbows = _elbows(model, ang, ph)
        ranges.update({nm: _range_deg(v) for nm, v in elbows.items()})
        if elbows:
            peak = max(float(np.max(np.abs(v))) for v in elbows.values())
            out["elbow_bend_max_deg"] = math.degrees(peak)
        # the swing arm's first link against the support arm's last: 0 at mid-swing (the
        # arms in one line); the hand swap maps it to minus itself
        sh = [ang[p, k] - ang[p, k - 1] for p in ph]
        shoulder = _across_catch(sh[:-1], sh[-1], -sh[-2][-1])
        ranges["shoulder"] = _range_deg(shoulder)
        out["shoulder_angle_max_deg"] = math.degrees(float(np.max(np.abs(shoulder))))
    if model.has_torso:
        t = model.torso_index()
        tor = [ang[p, t] for p in ph]
        torso = _across_catch(tor[:-1], tor[-1], tor[-2][-1])
        ranges["torso"] = _range_deg(torso)
        out["torso_swing_max_deg"] = math.degrees(float(np.max(np.abs(torso))))
    out["joint_ranges_deg"] = ranges
    return out


def _paths(model: Chain, rec: StrideRecord, ph: list[slice]) -> dict:
    """The centre of mass's backward travel, the swing hand's path and the clearances."""
    D = float(rec.stride_length)
    s = 1.0 if D >= 0 else -1.0  # along the direction of travel
    dist = max(abs(D), 1e-300)
    stride = slice(0, ph[-1].stop)
    com_x = s * np.asarray(rec.points["com"])[stride, 0]
    com_back = float(np.sum(np.maximum(-np.diff(com_x), 0.0)))
    body = [nm for nm in rec.points if not nm.endswith("hand")]
    clearance = min(float(-np.max(np.asarray(rec.points[nm])[stride, 1])) for nm in body)
    out = {
        "com_backward": com_back,
        "com_backward_fraction": com_back / dist,
        "body_clearance": clearance,
        "max_hand_height": float(rec.max_hand_height),
        "hand_overshoot": None,
        "hand_behind": None,
        "hand_backward": None,
        "hand_reaches_forward": None,
    }
    if model.has_swing_arm:
        free = slice(0, ph[-2].stop)  # mid-swing to the catch
        hand = np.asarray(rec.points["swing hand"])[free]
        x = s * (hand[:, 0] - float(rec.holds[0]))
        back = 2 * float(np.sum(np.maximum(-np.diff(x), 0.0)))  # both halves (mirror)
        out.update(
            hand_overshoot=max(float(np.max(x)) - abs(D), 0.0),
            hand_behind=max(-float(np.min(x)), 0.0),
            hand_backward=back,
            hand_reaches_forward=bool(back <= REACH_TOL * 2 * dist),
        )
    return out


def gait_descriptors(model: Chain, gait: Gait, rec: StrideRecord) -> dict:
    """Descriptors of the first simulated stride of a gait (JSON-ready values).

    Arguments:
        model: the model the record was simulated with.
        gait: its gait (continuous or ricochet).
        rec: a `StrideRecord` from `simulate_strides` (one stride is enough), with angles
            and rates.

    Returns:
        A dict (units in brackets):

        - timing: `period` [s], `stride_length` [m, signed: > 0 towards +x], `progress`
          (|stride| > 1 mm), `direction` ("forward", "backward" or "none"), `speed`
          [m/s, |stride| / period], `flight_time` [s], `flight_fraction` [of the period].
        - energy: `energy` [J, total, potential 0 at the ceiling], `kinetic_energy_mid_swing`
          [J], `mass` [kg], `specific_kinetic_energy` [J/kg, mid-swing]; the body's scale:
          `arm_reach` [m, shoulder to hand], `g` [m/s^2].
        - links: `peak_rates` [rad/s, per link, largest |rate| over the stride],
          `peak_rate` [rad/s], `link_sweep_deg` [deg, per link: how far its direction turns
          over the stride, max - min, followed through the hand swap; hand over hand, an arm
          link turns 180 deg a stride, a windmilling one 360 deg more], `link_sweep_max_deg`,
          `over_the_top` (a holding arm's link passes its upward vertical: the body swings
          over the handhold), `flight_rotation_deg` [deg, the body's rotation from release
          to catch; None for continuous contact], `flips` (whole turns of it),
          `turns_over` (over the top, a link sweeping a full turn, or a flip),
          `support_reversals` (how often the support link's rate changes sign before
          release or the section).
        - joints: `joint_ranges_deg` [deg, name -> [min, max]]: "support elbow" / "swing
          elbow" (five-link: the bend from the upper arm's direction to the forearm's, 0
          straight), "shoulder" (the swing arm's first link against the support arm's
          last: 0 with the arms in one line at mid-swing, +-180 deg with both arms along
          each other), "torso" (its absolute angle); `elbow_bend_max_deg`,
          `shoulder_angle_max_deg`, `torso_swing_max_deg` [deg, largest |angle|].
        - paths: `com_backward` [m, the centre of mass's backward travel over the stride],
          `com_backward_fraction` [of the stride]; the swing hand's (from letting go to
          the catch, frame of the support hold, x along the travel): `hand_overshoot` [m,
          beyond the hold it catches, and by symmetry behind the hold it left],
          `hand_behind` [m, behind the support hand after mid-swing], `hand_backward` [m,
          total backward travel], `hand_reaches_forward` (it moves forward all the way,
          within 1 % of its path), `hand_depth` [m, lowest point below the ceiling].
        - clearance: `body_clearance` [m, the smallest distance of any non-hand point
          below the ceiling; < 0: above it], `max_hand_height` [m, the highest any hand
          rose; > 0: above the ceiling].

    Raises:
        ValueError: if the record has no angles and rates or its first stride does not
            split into the gait's phases.
    """
    if rec.angles is None or rec.rates is None:
        raise ValueError("the stride record has no angles and rates: use simulate_strides")
    model = model.with_known_compliance()
    ph = _phases(rec, gait)
    out = _timing(model, gait, rec)
    out.update(_link_angles(model, gait, rec, ph))
    out.update(_joint_angles(model, rec, ph))
    out.update(_paths(model, rec, ph))
    return out
