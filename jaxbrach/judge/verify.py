"""What a found gait must satisfy (docs/physics.md, "What a found gait must satisfy"),
measured on its strides by
the JAX stride map (`stride.map`: the whole stride, the catch located by an event,
not assumed by symmetry) and checked: the checks a gait fails, each named with its value.

`verify_gait` runs the strides and measures; `violations` checks the measurements against
`TOLERANCES`.  The sampled NumPy strides (`stride.reconstruct.simulate_strides`) draw the
pictures and feed the gait descriptors; they do not decide whether a gait verifies.
"""

from __future__ import annotations

import math

TOLERANCES = {
    "residual": 1e-10,  # max |symmetry residual| (SI)
    "energy_drift": 1e-9,  # relative, along the strides
    "catch_speed": 1e-8,  # m/s, the grabbing hand at every catch
    "catch_height": 1e-8,  # m, |height| of the grabbing hand at a catch
    "max_hand_height": 1e-8,  # m: no hand rises above the ceiling during the stride
    "periodicity_error": 1e-6,  # state mismatch after a stride (angles mod 2 pi)
}
"""The bars of docs/physics.md, "What a found gait must satisfy" (periodicity: 1e-6 in state
units, angles mod 2 pi)."""

_WHAT = {
    "residual": "symmetry residual {v:.2g}",
    "energy_drift": "energy drift {v:.2g}",
    "catch_speed": "catch speed {v:.2g} m/s",
    "catch_height": "catch height {v:.2g} m",
    "max_hand_height": "a hand {v:.3g} m above the ceiling",
    "periodicity_error": "periodicity error {v:.2g}",
}


def violations(metrics: dict) -> list[str]:
    """The checks (docs/physics.md, "What a found gait must satisfy") that a gait's
    measurements fail.

    Arguments:
        metrics: measurements by name (`verify_gait`'s, plus `residual`); the names of
            `TOLERANCES` that are present are checked (`catch_height` by its magnitude),
            a missing or null one is skipped, a NaN fails; a `stride_failure` is reported
            first.

    Returns:
        One readable line per failed check (empty: the gait verifies), e.g. "a hand
        0.632 m above the ceiling (allowed 1e-08)".
    """
    out = [metrics["stride_failure"]] if metrics.get("stride_failure") else []
    for name, tol in TOLERANCES.items():
        value = metrics.get(name)
        if value is None:
            continue
        v = abs(float(value)) if name == "catch_height" else float(value)
        if math.isnan(v) or v > tol:
            out.append(f"{_WHAT[name].format(v=v)} (allowed {tol:g})")
    return out


def unfollowed(gait) -> str | None:
    """Why the stride map may not follow a gait's rule (None: it does).  It catches at the
    first rest of the shoulder (massless arms) or the first peak of the hand at the
    ceiling and releases at the first crossing of the release angle; a gait whose section
    or release comes after `crossing` > 1 zeros of theta_1's rate is tried on it
    (`stride_map_first`) and, where that fails, verified on its sampled reconstruction
    (`verification`)."""
    if gait.crossing != 1:
        return (
            f"crossing {gait.crossing}: the stride map follows the first crossing only, so "
            "the sampled reconstruction (catch at the solved section) verifies it"
        )
    return None


def verification(model, gait, sol, strides: int = 3) -> dict:
    """`verify_gait`'s measurements of a solved gait (`Solution`), and `verified_on`: "stride
    map", or where the stride map may not follow the gait (`unfollowed`: crossing > 1) and
    its run fails there (`stride_map_first`), the reason and what failed, and the
    measurements of its sampled reconstruction (`stride.reconstruct.simulate_strides`: the
    catch assumed at the symmetric time)."""
    import numpy as np

    p = np.asarray(sol.params)
    why = unfollowed(gait)
    if why is None:
        release, side = release_angle(gait, sol)
        m = verify_gait(model, gait, p[: model.n], release, strides, release_side=side)
        return {**m, "verified_on": "stride map"}
    t_r, t_s = float(sol.half.t_release), float(sol.half.t_section)
    m = stride_map_first(model, gait, p, strides, float(sol.residual_max), t_s)
    if m is not None and m["verified_on"] == "stride map":
        return m
    from ..stride.reconstruct import simulate_strides

    rec = simulate_strides(model, gait, p, t_r, t_s, strides)
    extra = {"state_errors": rec.state_errors, "catch_times": [rec.t_catch] * strides}
    extra.update(stride_failure=None, verified_strides=None, divergence=None)
    return {**rec.metrics(), **extra, "verified_on": on_reconstruction(gait, m)}


def on_reconstruction(gait, tried: dict | None) -> str:
    """`verified_on` of a gait verified on its sampled reconstruction: why the stride map
    did not verify it (`unfollowed`, or released by rate), with what `stride_map_first`
    reported where it was tried (`tried`, else None)."""
    why = unfollowed(gait) or "released by rate: the sampled reconstruction verifies it"
    return why if tried is None else f"{why} (on the stride map: {tried['verified_on']})"


def on_the_stride_map(gait) -> bool:
    """Whether the stride map runs a gait's verification: every gait it follows
    (`unfollowed`), and a crossing > 1 gait released at an angle, tried first
    (`stride_map_first`); not one released by rate at a crossing > 1."""
    return unfollowed(gait) is None or not (gait.ricochet and gait.release_on != "angle")


def stride_map_first(
    model, gait, p, strides: int, residual: float, t_section: float
) -> dict | None:
    """A `crossing` > 1 gait (params `p`, released at an angle, section at `t_section`) on
    the stride map: its measurements with `verified_on` "stride map" where they pass every
    check, else with what failed there; None where the stride map cannot take it
    (released by rate).  The stride map catches at the hand's first peak at the ceiling,
    which is a crossing-k continuous gait's catch too unless the hand touched the ceiling
    at rest at an earlier symmetric section (the root is then a crossing-1 gait swinging
    on past its catch); it ends a stride early where the swing recrosses the vertical and
    releases at the first crossing of the release angle; hence the fallback."""
    if gait.ricochet and gait.release_on != "angle":  # p[n] is a rate, not theta_rel
        return None
    n = model.n
    m = verify_gait(model, gait, p[:n], float(p[n]) if gait.ricochet else None, strides)
    t_catch = m["catch_times"][0]
    if not gait.ricochet and t_catch < t_section - 1e-6:
        return {
            **m,
            "verified_on": f"the hand is at the ceiling at rest at t = {t_catch:.6g} s, "
            f"before the section at {t_section:.6g} s, and is caught there",
        }
    failed = violations({**m, "residual": residual})
    return {**m, "verified_on": "stride map" if not failed else failed[0]}


def release_angle(gait, sol) -> tuple[float | None, float]:
    """(theta_rel in rad, its side +1/-1) of a solved gait as the stride map releases it
    (`verify_gait`): the release parameter of a gait released at an angle; for one
    released by rate, the angle theta_1 had at its release (the first time theta_1 reaches
    it is that release where theta_1's rate keeps its sign until then: `crossing` 1)."""
    import numpy as np

    if not gait.ricochet:
        return None, 1.0
    if gait.release_on == "angle":
        return float(np.asarray(sol.params)[-1]), 1.0
    a = float(np.asarray(sol.half.y_release)[0])
    return abs(a), 1.0 if a >= 0 else -1.0


def verify_gait(
    model, gait, rates, release: float | None = None, strides: int = 3, release_side: float = 1.0
) -> dict:
    """The verification of docs/physics.md measured on `strides` strides of the stride map, from
    the gait's start (all angles 0, `rates`), each stride from the last one's end.

    Arguments:
        model, gait: the gait's model and gait (objects or names).
        rates: its mid-swing rates (1/s).
        release: theta_rel (rad) of a ricochet gait; None for continuous contact.  A
            gait released by rate (`Gait(release_on="rate")`) is verified as the gait
            released at the angle where its solution released (|theta_1| there, and
            `release_side` its sign: `release_angle`).
        strides: strides simulated (>= 1).
        release_side: +1 (default): the release where theta_1 rises through
            +theta_rel, the shooting problem's rule, whichever way the gait starts; -1:
            through -theta_rel (`StrideSettings.release_side`).

    Returns:
        A dict of measurements (the keys `violations` checks, SI units):
        `stride_period` and `stride_length` (the first stride; the catch located),
        `energy` (J, at the start), `energy_drift` (relative: the largest |E - E0| at the
        integrator's steps of every stride, plastic losses included), `catch_speed` (m/s,
        largest over the catches; massless arms: the shoulder's radial speed),
        `catch_height` (m, largest |height| of a grabbing hand), `max_hand_height` (m, the
        highest free hand; massless arms: 0, their hands only touch the holds),
        `periodicity_error` (largest distance of a stride's end state from the start,
        angles mod 2 pi), `state_errors` and `catch_times` (per stride) and
        `stride_failure` (None, or what went wrong in which stride: a miss, a fall, an
        integration failure; `violations` reports it), `verified_strides` (how many
        strides from the first pass every check) and `divergence` (None, or where an
        unstable gait's round-off, amplified stride after stride, made a later stride
        fail: {"stride", "what", "growth_per_stride"}; the measurements are then those of
        the strides before it: `_measure`).
    """
    from ..stride.map import StrideSettings
    from ..stride.simulation import simulate_gait

    if strides < 1:
        raise ValueError(f"strides={strides}: verify at least one stride")
    settings = StrideSettings(release_side=float(release_side))
    sim = simulate_gait(model, gait, rates, release, strides=strides, settings=settings)
    return _measure(sim, strides)


AMPLIFIED = 100.0
"""A stride k >= 3 that fails after a clean stride 1 is the gait's instability, not a
flaw of the gait, where the deviation it started from, stride k-1's periodicity error, has
grown at least this many times stride 1's; so is a stride 2 that caught but ended off by at
least this many times stride 1's periodicity error (`_diverged`)."""


def _diverged(per: list[dict], errors: list[float], good: int) -> float | None:
    """The growth per stride of the deviation where stride good+1 (1-based; the first to
    fail, after a clean stride 1) failed because the gait amplified stride 1's round-off
    (`AMPLIFIED`), else None.  A stride 2 that caught at zero speed, conserved energy and
    kept its hands below the ceiling but ended too far from the start grew by its own error
    over stride 1's: a gait that multiplies a deviation ~1e4-fold in a stride cannot pass
    a 1e-6 bar after a 1e-9 stride 1 (an unstable gait; or massive hands' tangential
    catch, where a deviation d moves the catch by ~sqrt(d): `stability.floquet`).  Its
    other checks may fail by as much as that deviation (its start's energy is off by
    about as much), no more."""
    floor = max(errors[0], 1e-300)  # stride 1's periodicity error (0 would divide)
    if not 1 <= good < len(per):
        return None
    if good >= 2:
        grown = errors[good - 1] / floor
        return grown ** (1.0 / (good - 1)) if grown >= AMPLIFIED else None
    second, grown = per[1], errors[1] / floor
    if second["stride_failure"] or not (math.isfinite(grown) and grown >= AMPLIFIED):
        return None
    # it caught; any other check it fails, it fails by no more than its own deviation
    over = [k for k, tol in TOLERANCES.items() if k in second and abs(second[k]) > tol]
    return grown if all(abs(second[k]) <= errors[1] for k in over) else None


def _measure(sim, strides: int) -> dict:
    """`verify_gait`'s measurements of a `Simulation` of the gait itself.

    Stride k starts where stride k-1 ended, off the orbit by the round-off of the strides
    before it; an unstable gait amplifies that deviation stride after stride until a stride
    misses its catch.  So where stride 1 passes every check and a later stride k fails
    after the deviation has grown `AMPLIFIED`-fold (`_diverged`), the measurements are
    those of strides 1..k-1, `verified_strides` is k-1 and `divergence` says what stride k
    did and how fast the deviation grew; any other failure is the gait's
    (`stride_failure`, measurements of every stride)."""
    runs = sim.strides
    e0 = float(sim.energy0)
    scale = max(abs(e0), 1e-300)
    # stride k starts where stride k-1 ended; along it E is within energy_drift of its
    # start energy less what its catch took: |E - E0| <= |E_start - E0| + drift + lost
    starts = [e0] + [float(s["energy"]) for s in runs[:-1]]
    drifts = [
        (abs(e - e0) + float(s["energy_drift"]) + float(s["energy_lost"])) / scale
        for e, s in zip(starts, runs, strict=True)
    ]
    per = [_one_stride(s, k, d) for k, (s, d) in enumerate(zip(runs, drifts, strict=True))]
    errors = [m["periodicity_error"] for m in per]
    good = next((k for k, m in enumerate(per) if violations(m)), len(per))
    divergence, kept = None, len(per)
    if (growth := _diverged(per, errors, good)) is not None:
        divergence = {
            "stride": good + 1,
            "what": violations(per[good])[0],
            "growth_per_stride": growth,
        }
        kept = good
    used = per[:kept]
    first = runs[0]
    return {
        "stride_period": float(first["stride_time"]),
        "stride_length": float(first["stride_length"]),
        "energy": e0,
        "energy_drift": max(m["energy_drift"] for m in used),
        "catch_speed": max(m["catch_speed"] for m in used),
        "catch_height": max(m["catch_height"] for m in used),
        "max_hand_height": max(m["max_hand_height"] for m in used),
        "periodicity_error": max(errors[:kept]),
        "state_errors": errors,
        "catch_times": [float(s["catch_time"]) for s in runs],
        "stride_failure": None if divergence else _stride_failure(runs, strides),
        "verified_strides": good,
        "divergence": divergence,
    }


def _one_stride(s: dict, k: int, drift: float) -> dict:
    """The checked measurements of stride k (0-based) alone."""
    return {
        "stride_failure": _stride_failure([s], 1, first=k + 1),
        "energy_drift": drift,
        "catch_speed": float(s["catch_speed"]),
        "catch_height": abs(float(s["catch_height"])),
        "max_hand_height": float(s["clearance"]),
        "periodicity_error": float(s["periodicity_error"]),
    }


def _stride_failure(runs: list, strides: int, first: int = 1) -> str | None:
    """What went wrong with the strides of a gait (None: every stride caught); `first`:
    the number of the first stride of `runs`.  A stride whose support link swung back
    through the vertical before the catch (the stride map's `missed`) and then caught is
    no failure: a five-link forearm can turn back while the body travels on (its
    periodicity and catch are checked as any other's)."""
    for k, s in enumerate(runs, start=first):
        if s["status"] != "successful":
            return f"stride {k}: {s['status'].replace('_', ' ')}"
        if s["fell"]:
            return f"stride {k} fell (no handhold within reach)"
        if s["missed"] and not s["caught"]:
            return f"stride {k} missed the handhold"
    if len(runs) < strides:
        return f"only {len(runs)} of {strides} strides ran"
    return None
