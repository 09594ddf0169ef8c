"""Stride reconstruction and verification.

A solved half stride (mid-swing -> section at time t_s) gives the whole stride
by symmetry: the catch comes at t_s (continuous contact) or at 2 t_s - t_rel
(ricochet, the mirror of the release), and one stride lasts 2 t_s.  Here the
stride is *simulated forward* through those phases, the hands are swapped at
the catch and the next stride starts from the simulated state, so that energy,
catch speed, ceiling clearance and periodicity are measured, not assumed.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.shooting import initial_state
from ..gait.symmetry import swap_pairs
from ..hybrid.phases import Integrator, run_to_time
from ..infra.arrays import host_array
from ..infra.jit import jit
from ..model.chain import Chain

PINNED, FLIGHT = 0, 1

# Settings of verification runs (shared, so that their compiled programs are reused).
VERIFY = Integrator(rtol=1e-13, atol=1e-13, max_steps=16384)
VERIFY_SAMPLES = 65


def _segment(model: Chain, free: bool, y0, t0, t1, integ: Integrator, nsave: int):
    """Integrate one phase from t0 to t1, `nsave` equally spaced samples: (ts, ys, energy,
    points, ok).  Times and state go in as arrays, so one compiled program serves every
    gait (Python floats would be static and recompile for each new time)."""
    out = _segment_jit(model, free, host_array(y0), host_array(t0), host_array(t1), integ, nsave)
    return jax.tree.map(np.asarray, out)  # on the host from here: no eager jax operations


@jit(store="stride-segment")
def _segment_jit(model: Chain, free: bool, y0, t0, t1, integ: Integrator, nsave: int):
    import diffrax  # (where traced: a process of stored programs does without, `phases`)

    ts = jnp.linspace(t0, t1, nsave)
    sol = run_to_time(model, free, y0, t0, t1, integ, diffrax.SaveAt(ts=ts))
    ys = sol.ys
    energy = eqx.filter_vmap(lambda y: model.energy(y, free))(ys)
    pts = eqx.filter_vmap(lambda y: model.points(y, free))(ys)
    ok = sol.result == diffrax.RESULTS.successful
    return ts, ys, energy, pts, ok


@jit(store="stride-kinematics")
def _kinematics(model: Chain, y, free: bool):
    """Points, swing-hand velocity (zeros if virtual) and shoulder velocity, in one program."""
    pts = model.points(y, free)
    v_hand = model.point_velocity(y, "swing hand", free) if model.has_swing_arm else jnp.zeros(2)
    return pts, v_hand, model.shoulder(y, free)[1]


def preload_sampled_stride(model: Chain, gait: Gait, integ=VERIFY, samples=VERIFY_SAMPLES):
    """Have the programs of `simulate_strides` for this model and gait loaded on a
    background thread (`infra.stored.preload`; nothing runs)."""
    from ..infra.stored import preload

    model = model.with_known_compliance()  # as `simulate_strides` runs it
    n = model.n
    pinned, free, t = np.zeros(2 * n), np.zeros(2 * n + 4), np.asarray(0.0)
    preload(_segment_jit, model, False, pinned, t, t, integ, samples)
    if gait.ricochet:
        preload(_release, model, pinned)
        preload(_segment_jit, model, True, free, t, t, integ, samples)
    preload(_kinematics, model, free if gait.ricochet else pinned, gait.ricochet)
    preload(_energy, model, pinned)


def hand_swap(model: Chain, y_pinned_or_free, free: bool, hold_x: float):
    """Catch with the swing hand and relabel: returns (new pinned state, new hold x,
    catch speed, catch height).

    Rates carry over (a zero-speed catch changes no velocity); the speed the hand
    had is returned as the catch speed.  For a massless swing arm the new support
    arm is placed from the shoulder forward to the ceiling.
    """
    n = model.n
    y = np.asarray(y_pinned_or_free)
    if free:
        theta, dtheta = y[2 : n + 2], y[n + 4 :]
    else:
        theta, dtheta = y[:n], y[n:]
    pts, v_hand, v_sh = _kinematics(model, y, free)
    pts = {k: np.asarray(v) for k, v in pts.items()}
    offset = np.array([hold_x, 0.0]) if not free else np.zeros(2)
    new_theta = theta.copy()
    new_rate = dtheta.copy()
    if model.has_swing_arm:
        hand = pts["swing hand"] + offset
        v = np.asarray(v_hand)
        speed = float(np.hypot(*v))
        height = float(hand[1])
        for a, b in swap_pairs(model):
            new_theta[a], new_theta[b] = theta[b] + np.pi, theta[a] + np.pi
            new_rate[a], new_rate[b] = dtheta[b], dtheta[a]
        new_hold = float(hand[0])
    else:
        sh = pts["shoulder"] + offset
        vsh = np.asarray(v_sh)
        reach = float(model.arm_reach)
        dx = np.sqrt(max(reach**2 - sh[1] ** 2, 0.0))
        new_hold = float(sh[0] + dx)
        th = np.arctan2(sh[0] - new_hold, -sh[1])  # u(th) points hand -> shoulder
        et = np.array([np.cos(th), np.sin(th)])
        ur = np.array([np.sin(th), -np.cos(th)])
        new_theta[0] = th
        new_rate[0] = float(vsh @ et) / reach
        speed = abs(float(vsh @ ur))
        height = float(np.hypot(*(sh - np.array([new_hold, 0.0]))) - reach)
    new_theta = new_theta - 2 * np.pi * np.round(new_theta / (2 * np.pi))
    return np.concatenate([new_theta, new_rate]), new_hold, speed, height


@jit(store="stride-release")
def _release(model, y):
    return model.release(y)


@jit(store="stride-energy")
def _energy(model, y):
    return model.energy(y)


@dataclasses.dataclass
class StrideRecord:
    """Samples and measurements of simulated strides (NumPy arrays, world frame).

    Attributes:
        times: (N,) sample times (s, from the first mid-swing state).
        phase: (N,) 0 pinned, 1 flight.
        stride: (N,) the stride index of each sample.
        energy: (N,) total energy (J; potential energy 0 at the ceiling).
        points: name -> (N, 2) world positions ("shoulder", "swing hand", ...).
        holds: the handholds' x positions (m), one more than the strides.
        t_release: release time in a stride (s; the section time for continuous contact).
        t_section: section time (s): half the stride period.
        t_catch: catch time in a stride (s).
        stride_period: one stride (s).
        stride_length: the first stride's hold advance (m).
        energy0: the energy at the start (J).
        energy_drift: max relative energy drift over the first stride.
        energy_drift_all: the same over all strides.
        catch_speed: the largest grabbing-hand speed at a catch (m/s).
        catch_height: the largest |height| of a grabbing hand at a catch (m).
        periodicity_error: the largest state mismatch after a stride (angles mod 2 pi).
        max_hand_height: the highest any hand rose (m; > 0: above the ceiling).
        integration_ok: whether every phase integrated successfully.
        state_errors: the periodicity error after each stride.
        angles, rates: (N, n) link angles (rad) and rates (1/s) in each phase's own labels
            (after a catch the hands are relabelled and the new support links' angles
            wrapped to (-pi, pi]); `judge.descriptors` reads them.
    """

    times: np.ndarray
    phase: np.ndarray
    stride: np.ndarray
    energy: np.ndarray
    points: dict
    holds: list
    t_release: float
    t_section: float
    t_catch: float
    stride_period: float
    stride_length: float
    energy0: float
    energy_drift: float
    energy_drift_all: float
    catch_speed: float
    catch_height: float
    periodicity_error: float
    max_hand_height: float
    integration_ok: bool
    state_errors: list = dataclasses.field(default_factory=list)
    angles: np.ndarray | None = None
    rates: np.ndarray | None = None

    def metrics(self) -> dict:
        return {
            "section_time": self.t_section,
            "stride_period": self.stride_period,
            "stride_length": self.stride_length,
            "energy": self.energy0,
            "energy_drift": self.energy_drift,
            "catch_speed": self.catch_speed,
            "catch_height": self.catch_height,
            "periodicity_error": self.periodicity_error,
            "max_hand_height": self.max_hand_height,
        }


def _add_samples(recs: dict, ts, E, pts, phase: int, k: int, shift: float, period: float, ys):
    """Append one phase's samples to `recs`, in stride k's time and shifted to world x;
    `ys` (pinned or free states) give the link angles and rates."""
    ys = np.asarray(ys)
    n = ys.shape[1] // 2 - (2 if phase == FLIGHT else 0)
    q0 = 2 if phase == FLIGHT else 0
    recs["angles"].append(ys[:, q0 : q0 + n])
    recs["rates"].append(ys[:, ys.shape[1] // 2 + q0 : ys.shape[1] // 2 + q0 + n])
    recs["t"].append(np.asarray(ts) + k * period)
    recs["phase"].append(np.full(len(ts), phase))
    recs["stride"].append(np.full(len(ts), k))
    recs["E"].append(np.asarray(E))
    recs["pts"].append({nm: np.asarray(v) + np.array([shift, 0.0]) for nm, v in pts.items()})


def _simulate_stride(
    model: Chain, gait: Gait, y, hold: float, k: int, times: tuple, integ, samples, recs: dict
):
    """Stride k from pinned state y at `hold`: (end state, new hold, catch speed, catch
    height, integration ok), its samples appended to `recs`."""
    t_r, t_catch, period = times
    if gait.ricochet:
        ts, ys, E, pts, ok = _segment(model, False, y, 0.0, t_r, integ, samples)
        _add_samples(recs, ts, E, pts, PINNED, k, hold, period, ys)
        yf = np.asarray(_release(model, ys[-1]))
        ts, ys, E, pts, ok2 = _segment(model, True, yf, t_r, t_catch, integ, samples)
        _add_samples(recs, ts, E, pts, FLIGHT, k, hold, period, ys)
        ok_catch = bool(ok) & bool(ok2)
        # the flight state is relative to the current hold: shift it to world x
        y_catch, free = np.asarray(ys[-1]).copy(), True
        y_catch[0] += hold
    else:
        ts, ys, E, pts, ok = _segment(model, False, y, 0.0, t_catch, integ, samples)
        _add_samples(recs, ts, E, pts, PINNED, k, hold, period, ys)
        ok_catch = bool(ok)
        y_catch, free = np.asarray(ys[-1]), False
    y_new, new_hold, speed, height = hand_swap(model, y_catch, free, hold)
    ts, ys, E, pts, ok = _segment(model, False, y_new, t_catch, period, integ, samples)
    _add_samples(recs, ts, E, pts, PINNED, k, new_hold, period, ys)
    return np.asarray(ys[-1]), new_hold, speed, height, ok_catch & bool(ok)


def _periodicity_error(y, y0, n: int) -> float:
    """Max |state difference| after a stride, angles taken modulo 2 pi."""
    dth = y[:n] - y0[:n]
    dth = dth - 2 * np.pi * np.round(dth / (2 * np.pi))
    return float(np.max(np.abs(np.concatenate([dth, y[n:] - y0[n:]]))))


def _stride_record(
    model: Chain, recs: dict, y0, holds, clock: tuple, catches: tuple, errors, ok_all: bool
) -> StrideRecord:
    """The `StrideRecord` of the collected samples, catches and periodicity errors."""
    t_r, t_s, t_catch, period = clock
    catch_speeds, catch_heights = catches
    times = np.concatenate(recs["t"])
    energy = np.concatenate(recs["E"])
    points = {nm: np.concatenate([p[nm] for p in recs["pts"]]) for nm in recs["pts"][0]}
    E0 = float(_energy(model, np.asarray(y0, float)))
    first = np.concatenate(recs["stride"]) == 0
    drift = float(np.max(np.abs(energy[first] - E0)) / max(abs(E0), 1e-300))
    drift_all = float(np.max(np.abs(energy - E0)) / max(abs(E0), 1e-300))
    if model.has_swing_arm:
        hand_names = [nm for nm in points if nm.endswith("hand")]
        max_h = float(max(np.max(points[nm][:, 1]) for nm in hand_names))
    else:  # massless arms: the hands are only placed at the holds (catch height above)
        max_h = float(max(catch_heights))
    return StrideRecord(
        times=times,
        phase=np.concatenate(recs["phase"]),
        stride=np.concatenate(recs["stride"]),
        energy=energy,
        points=points,
        holds=holds,
        t_release=t_r,
        t_section=t_s,
        t_catch=t_catch,
        stride_period=period,
        stride_length=float(holds[1] - holds[0]),
        energy0=E0,
        energy_drift=drift,
        energy_drift_all=drift_all,
        catch_speed=float(max(catch_speeds)),
        catch_height=float(max(abs(h) for h in catch_heights)),
        periodicity_error=float(max(errors)),
        max_hand_height=max_h,
        integration_ok=ok_all,
        state_errors=errors,
        angles=np.concatenate(recs["angles"]),
        rates=np.concatenate(recs["rates"]),
    )


def simulate_strides(
    model: Chain,
    gait: Gait,
    params,
    t_release: float,
    t_section: float,
    strides: int = 3,
    integ: Integrator | None = None,
    samples: int = VERIFY_SAMPLES,
) -> StrideRecord:
    """Simulate `strides` strides from the mid-swing state of a solved gait.

    Arguments:
        model: the model.
        gait: the gait.
        params: (rates..., theta_rel) of the solution.
        t_release, t_section: from the solution's half stride (`sol.half.t_release`,
            `sol.half.t_section`).
        strides: how many strides, each started from the previous one's simulated end.
        integ: the integration settings (default: Dopri8 at 1e-13).
        samples: samples per phase (for energy, ceiling clearance and pictures).

    Returns:
        A `StrideRecord`: the samples and the verification metrics (docs/physics.md,
        "What a found gait must satisfy").
    """
    if integ is None:
        integ = VERIFY
    model = model.with_known_compliance()  # held fixed: one elbow form compiled
    n = model.n
    params = np.asarray(params, float)
    y0 = initial_state(model, params[:n])  # (NumPy: concrete rates)
    t_s, t_r = float(t_section), float(t_release)
    period = 2 * t_s
    t_catch = 2 * t_s - t_r if gait.ricochet else t_s
    recs = {"t": [], "phase": [], "stride": [], "E": [], "pts": [], "angles": [], "rates": []}
    hold = 0.0
    holds = [hold]
    y = y0.copy()
    catch_speeds, catch_heights, errors = [], [], []
    ok_all = True
    for k in range(strides):
        y, new_hold, speed, height, ok = _simulate_stride(
            model, gait, y, hold, k, (t_r, t_catch, period), integ, samples, recs
        )
        catch_speeds.append(speed)
        catch_heights.append(height)
        ok_all &= ok
        errors.append(_periodicity_error(y, y0, n))
        hold = new_hold
        holds.append(hold)
    clock = (t_r, t_s, t_catch, period)
    return _stride_record(
        model, recs, y0, holds, clock, (catch_speeds, catch_heights), errors, ok_all
    )
