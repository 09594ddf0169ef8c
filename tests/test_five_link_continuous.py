"""A continuous-contact five-link gait (docs/physics.md, "The symmetry conditions", predicts
them; the publication did not simulate one), found as the zero-flight end of a five-link
ricochet family: a 2000-guess five-link ricochet search at 22.3 deg (box -20..20 1/s per
rate) finds
(31.9186, -48.2982, -1.97887, 12.0102, 6.96304), whose release family, continued upwards,
runs into zero flight at 165.37 deg.  With a two-link support arm theta_1 still moves at
the continuous section, so the flight time is linear in theta_rel there: the family ends
in theta_rel itself (`continuation.zero_flight`), and a continuous gait starts its family
released just before its section."""

import math

import numpy as np
import pytest

import jaxbrach as jb

NEAR_END = [56.46282477933179, -97.26282457033727, 13.85974298479346, -5.252446973058812,
            11.703815386765054, math.radians(164.92747)]  # fmt: skip
"""A point of that family, 1.1 ms of flight from its end (the continuation's own point)."""


@pytest.fixture(scope="module")
def end_family():
    return jb.continue_gait(jb.five_link(), jb.Gait("ricochet"), NEAR_END, "release")


def test_a_five_link_ricochet_family_ends_at_a_continuous_five_link_gait(end_family):
    br = end_family.branch
    assert br.ended == "zero_flight" and br.points[-1].flight_time < 1e-3
    flights = [p.flight_time for p in br.points]
    assert all(b < a for a, b in zip(flights, flights[1:]))
    assert math.degrees(br.points[-1].param) == pytest.approx(165.37, abs=0.05)
    gait = end_family.end_gait
    assert end_family.end_gait_def.kind == "continuous" and bool(gait.converged)
    assert float(gait.residual_max) <= 1e-10
    # the end gait is the branch's end: its rates within the last point's flight of them
    last = np.asarray(br.points[-1].point[:5])
    assert np.max(np.abs(np.asarray(gait.params) - last)) < 0.05
    rep = jb.report(gait, strides=3)
    # periodic over its first stride; the tangential catch of massive hands amplifies stride
    # 1's round-off (~2e-9) ~3e4-fold in stride 2: verified over one stride, said so
    assert rep["verified"] and rep["verified_on"] == "stride map", rep["violations"]
    assert rep["verified_strides"] == 1 and rep["periodicity_errors"][0] <= 1e-8
    assert rep["divergence"]["stride"] == 2 and rep["divergence"]["growth_per_stride"] > 1e3
    assert rep["energy_drift"] <= 1e-9 and rep["catch_speed"] <= 1e-8
    assert rep["stride_length"] == pytest.approx(-0.0362, abs=1e-3)


def test_a_continuous_five_link_gait_starts_its_ricochet_family_in_the_release(end_family):
    """From the continuous gait, "release" follows the same ricochet family back: flight
    growing from zero as the release moves earlier, every point converged, the point at
    163 deg the one the family had passed (to the corrector's tolerance)."""
    gait = end_family.end_gait
    fam = jb.continue_gait(
        jb.five_link(), jb.Gait("continuous"), np.asarray(gait.params), "release", 163.0
    )
    br = fam.branch
    assert br.ended == "reached" and fam.start_gait.kind == "continuous"
    flights = [p.flight_time for p in br.points]
    assert 0 < flights[0] < 1e-3 and all(b > a for a, b in zip(flights, flights[1:]))
    assert max(p.residual for p in br.points) <= 1e-10
    there = jb.solve(jb.five_link(), jb.Gait("ricochet"), NEAR_END[:5], release_deg=163.0)
    assert np.allclose(br.points[-1].point[:5], np.asarray(there.params[:5]), atol=1e-6)


CROSSING_3 = [-11.1231563, 21.2175162, -3.0453009, 30.3315583, 4.1018922]
"""A continuous five-link gait whose section is the 3rd zero of the shoulder's vertical
velocity: Newton from the last point (0.76 ms of flight, 45.59 deg) of the release family
of a five-link ricochet search gait at 30 deg, (1.584, -0.558, 7.262, 24.475, 7.992),
converged to it (its section 17 ms before that point's release: near the family's end, not
at it)."""


def test_a_continuous_five_link_gait_with_a_real_stride_verifies_over_three_strides():
    """An isolated gait (family dimension 0, the prediction of docs/physics.md), forward 0.8298 m a
    stride, elbows bent up to 62 deg at the catch: on the stride map its catch is located
    at the solved section stride after stride, the round-off growing only ~5x a stride."""
    five, gait = jb.five_link(), jb.Gait("continuous", crossing=3)
    sol = jb.solve(five, gait, CROSSING_3)
    assert bool(sol.converged) and float(sol.residual_max) <= 1e-10
    assert np.allclose(np.asarray(sol.params), CROSSING_3, atol=1e-6)
    rep = jb.report(sol, strides=3)
    assert rep["verified"] and rep["verified_on"] == "stride map", rep["violations"]
    assert rep["verified_strides"] == 3 and rep["divergence"] is None
    assert max(rep["periodicity_errors"]) <= 1e-8 and rep["energy_drift"] <= 1e-9
    for t in rep["catch_times"]:
        assert t == pytest.approx(float(sol.half.t_section), abs=1e-8)
    assert rep["stride_length"] == pytest.approx(0.8298158, abs=1e-6)
    dim, _ = jb.family_dimension(five, gait, sol.params)
    assert dim == 0
