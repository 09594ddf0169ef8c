"""The zero-flight end of a ricochet family (docs/physics.md, "Continuous contact as the
end of a ricochet family"): a continuous-contact gait released at its own section is a ricochet
of no flight.  How that end is met depends on the support arm:

- one link (the two- and three-link models): the continuous section is theta_1's rate
  = 0, where theta_1 peaks, so near the end theta_rel moves only quadratically in the
  support arm's rate at release; the release angle is a singular parameter there and the
  end is solved released by rate (`ZERO_FLIGHT_EPS`, `ZERO_FLIGHT_FACTORS`);
- several links (the five-link model's forearm and upper arm): at the section theta_1
  still moves, so the flight time is linear in theta_rel there and the family runs into
  its end in theta_rel itself (`Continuation.zero_flight_s`); it starts a release
  `ZERO_FLIGHT_DELTAS` before the section.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ..gait.gaits import Gait
from ..gait.problem import ShootingProblem, rate_name
from ..gait.symmetry import continuous_section_uses_rate
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..model.chain import Chain
from ..solver.newton import Newton, newton_solve
from ..solver.results import RESULTS
from ..solver.solve import Solution, solve
from .branch import start
from .corrector import Metric, unit_scales
from .points import Branch, Continuation, Follower, Point

ZERO_FLIGHT_EPS = (0.01, 0.03, 0.1)
"""Start of a continuous -> ricochet family (one-link support arm): released at rate
eps * max |rate|, the first of these whose point also corrects in the release angle (nearer
zero flight the release is almost tangent, theta_1 peaking just after it, and the
integrator can step over it)."""

ZERO_FLIGHT_DELTAS = (1e-3, 3e-3, 1e-2)
"""Start of a continuous -> ricochet family (longer support arm): released this much (rad)
before theta_1's angle at the section, the first that corrects."""

ZERO_FLIGHT_FACTORS = (0.7, 0.45, 0.25, 0.1, 0.03, 1e-2, 1e-3, 1e-5)
"""Release-by-rate solves towards a zero-flight end (one-link support arm), in units of the
last point's release rate (epsilon = 0 itself is not used: its flight has no length, so the
apex is no event)."""


def shrinking(br: Branch) -> bool:
    """Whether a ricochet branch's flight was shrinking at its end."""
    if not br.problem.gait.ricochet or len(br.points) < 3:
        return False
    fl = [p.flight_time for p in br.points]
    return fl[-1] < fl[-2] and fl[-1] < 0.5 * max(fl)


def end_rates(model: Chain, gait: Gait, br: Branch, fix_rates, integ: Integrator):
    """The rates at the zero-flight end of a ricochet branch whose flight was shrinking
    (`shrinking`), or None where it has none.  One-link support arm: solved released by
    rate from the last point (`finish_zero_flight`).  Longer support arm: the branch's last
    point, where the branch itself ended at zero flight (its flight below
    `Continuation.zero_flight_s`); a branch that stopped earlier (ds_min) has not shown
    one."""
    if continuous_section_uses_rate(model):
        return finish_zero_flight(model, gait, br.points[-1], fix_rates, integ)
    if br.ended != "zero_flight":
        return None
    return np.asarray(br.points[-1].point[: model.n])


def finish_zero_flight(model: Chain, gait: Gait, p: Point, fix_rates, integ: Integrator):
    """The rates at the zero-flight end of a ricochet branch whose flight was shrinking
    (one-link support arm): near that end the release angle is a singular parameter
    (theta_1 peaks there), so the last stretch is solved released by rate, epsilon from the
    last point's release rate towards 0 (`ZERO_FLIGHT_FACTORS`).  Returns the rates, or
    None where a solve fails (no zero-flight end)."""
    problem = _by_rate(model, gait, fix_rates)
    rates = np.asarray(p.point[: model.n])
    eps0 = abs(p.release_rate)
    for f in ZERO_FLIGHT_FACTORS:
        pt = jnp.asarray([*rates, eps0 * f])
        out = _newton(problem, problem.pack(pt), pt, integ)
        if out.result != RESULTS.successful:
            return None
        rates = np.asarray(out.point[: model.n])
    return rates


def first_point(
    problem: ShootingProblem,
    model: Chain,
    gait: Gait,
    point,
    fix_rates,
    integ: Integrator,
    settings: Continuation,
) -> tuple[Follower, Point]:
    """(follower, first point) of the ricochet family (`problem`: rates and release, the
    release last) of the continuous gait at `point`, oriented away from zero flight.

    Raises:
        RuntimeError: when no start corrects (the last reason), or (longer support arm)
            the support arm's angle at the section is no release angle.
    """
    if not continuous_section_uses_rate(model):
        return _regular_first(problem, model, gait, point, integ, settings)
    err = None
    for factor in ZERO_FLIGHT_EPS:
        try:
            x0, tau0, pt = zero_flight_start(
                problem, model, gait, point[: model.n], fix_rates, integ, factor
            )
            metric = Metric.make(unit_scales(problem, x0, None), settings.theta)
            follower = Follower(problem, jnp.asarray(pt), metric, integ)
            first = start(follower, x0, 1.0)
        except RuntimeError as e:  # too near the tangent release: try a longer first flight
            err = e
            continue
        return follower, _oriented(first, tau0 / np.asarray(metric.scale), metric)
    raise RuntimeError(f"no ricochet family starts at this continuous gait ({err})")


def _regular_first(problem, model, gait, point, integ, settings):
    """A longer support arm: released `ZERO_FLIGHT_DELTAS` before theta_1's angle at the
    section (theta_1 rising there), corrected at that release, the release decreasing
    (an earlier release, a longer flight)."""
    cont = Gait("continuous", crossing=gait.crossing)
    sol = solve(model, cont, list(np.asarray(point[: model.n], float)), integrator=integ)
    if not bool(sol.converged):
        raise RuntimeError(f"the continuous gait does not solve: {RESULTS[sol.result]}")
    y = np.asarray(sol.half.y_section)
    theta1, rate1 = math.remainder(float(y[0]), 2 * math.pi), float(y[model.n])
    if not (0.0 < theta1 < math.pi and rate1 > 0.0):
        raise RuntimeError(
            f"at its section theta_1 = {math.degrees(theta1):.4g} deg with rate {rate1:.4g} "
            "1/s: a ricochet releases where theta_1 rises through a release angle in "
            "(0, 180) deg; continue its mirror image (every rate negated)"
        )
    rates = np.asarray(sol.params[: model.n])
    err = None
    for delta in ZERO_FLIGHT_DELTAS:
        x0 = np.asarray(problem.pack(jnp.asarray([*rates, theta1 - delta])))
        metric = Metric.make(unit_scales(problem, x0, None), settings.theta)
        follower = Follower(problem, jnp.asarray([*rates, theta1 - delta]), metric, integ)
        try:
            return follower, start(follower, x0, -1.0)
        except RuntimeError as e:  # the release too near the catch: release earlier
            err = e
    raise RuntimeError(f"no ricochet family starts at this continuous gait ({err})")


def _oriented(p: Point, direction: np.ndarray, metric: Metric) -> Point:
    w = np.asarray(metric.weight)
    if np.sum(w * p.tau * direction) < 0:
        return dataclasses.replace(p, tau=-p.tau, det=-p.det)
    return p


def _by_rate(model: Chain, gait: Gait, fix_rates) -> ShootingProblem:
    by_rate = Gait("ricochet", crossing=gait.crossing, release_on="rate")
    free = tuple(rate_name(i) for i in range(model.n) if i not in fix_rates)
    return ShootingProblem(model.with_known_compliance(free), by_rate, free)


def zero_flight_start(
    problem: ShootingProblem,
    model: Chain,
    gait: Gait,
    rates,
    fix_rates,
    integ: Integrator,
    factor: float = 0.01,
):
    """The first point of the ricochet family (`problem`: rates and release) of a
    continuous-contact gait (one-link support arm): released by rate at eps and 2 eps (eps
    = factor * max |rate|), each solved for the rates; returns (x at eps with theta_rel =
    theta_1 at that release, the secant direction in unscaled units, the point).

    Raises:
        RuntimeError: if either release-by-rate solve fails.
    """
    by_rate = _by_rate(model, gait, fix_rates)
    eps = factor * float(np.max(np.abs(rates)))
    xs = []
    for e in (eps, 2 * eps):
        pt = jnp.asarray([*rates, e])
        out = _newton(by_rate, by_rate.pack(pt), pt, integ)
        if out.result != RESULTS.successful:
            raise RuntimeError(
                f"the continuous gait does not start a ricochet family: released at rate "
                f"{e:.3g} 1/s, {RESULTS[out.result]}"
            )
        theta_rel = float(out.half.y_release[0])
        xs.append(np.asarray([*np.asarray(out.point[: model.n]), theta_rel]))
        rates = np.asarray(out.point[: model.n])
    x0 = np.asarray(problem.pack(jnp.asarray(xs[0])))
    x1 = np.asarray(problem.pack(jnp.asarray(xs[1])))
    return x0, x1 - x0, xs[0]


_newton_jit = jit(newton_solve, store="zero-flight-newton")


def _newton(problem, u0, point, integ):
    return _newton_jit(problem, u0, point, Newton(method="newton"), integ)


def end_gait(
    model: Chain, gait: Gait, rates, p: Point, fix_rates=()
) -> tuple[Gait, Solution | None]:
    """The continuous-contact gait at a ricochet branch's zero-flight end, from the rates
    there: Newton at the branch's crossing and the next (the one whose section time is
    nearest the last release time wins)."""
    best = (None, None, math.inf)
    for crossing in (gait.crossing, gait.crossing + 1):
        g = Gait("continuous", crossing=crossing)
        try:
            sol = solve(model, g, rates, fix_rates=tuple(fix_rates))
        except ValueError:  # no square continuous problem (e.g. a family): no end gait
            return g, None
        gap = abs(float(sol.half.t_section) - p.t_release)
        if bool(sol.converged) and gap < best[2]:
            best = (g, sol, gap)
    return (best[0] or Gait("continuous", crossing=gait.crossing)), best[1]
