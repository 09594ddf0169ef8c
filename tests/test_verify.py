"""The verification engine (docs/physics.md, "What a found gait must satisfy"): the checks
measured on the JAX stride map, the catch located, not assumed by symmetry."""

import math

import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.gait.shooting import initial_state
from jaxbrach.judge.verify import verify_gait, violations
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stride.map import stride_map

TWO_LINK = list(published_rates("two-link", "continuous"))
RIGID = list(published_rates("rigid-body", "continuous"))


@pytest.fixture(scope="module")
def two_link():
    model = jb.two_link()
    sol = jb.solve(model, "continuous", TWO_LINK)
    assert bool(sol.converged)
    return model, sol


def test_published_gait_verifies_with_its_catch_located(two_link):
    model, sol = two_link
    m = verify_gait(model, "continuous", np.asarray(sol.params), None, strides=3)
    assert violations({**m, "residual": float(sol.residual_max)}) == []
    assert m["stride_failure"] is None and len(m["state_errors"]) == 3
    assert m["periodicity_error"] <= 1e-8 and m["catch_speed"] <= 1e-8
    assert m["energy_drift"] <= 1e-9 and m["max_hand_height"] <= 1e-9
    # located, the catch is where the symmetry puts it: at the section (continuous)
    for k, t in enumerate(m["catch_times"]):
        assert t == pytest.approx(float(sol.half.t_section), abs=1e-9), k
    assert m["stride_length"] == pytest.approx(float(sol.stride_length), abs=1e-9)
    assert m["stride_period"] == pytest.approx(float(sol.period), abs=1e-9)


def test_the_report_verifies_on_the_stride_map(two_link):
    model, sol = two_link
    rep = jb.report(sol, strides=2)
    m = verify_gait(model, "continuous", np.asarray(sol.params), None, strides=2)
    for key in ("energy_drift", "catch_speed", "periodicity_error", "max_hand_height"):
        assert rep[key] == m[key], key
    assert rep["periodicity_errors"] == m["state_errors"] and rep["verified"]
    assert rep["catch_times"] == m["catch_times"] and rep["stride_failure"] is None


def test_more_energy_catches_with_speed_and_fails(two_link):
    """Rates 0.1 % up: the hand reaches the ceiling moving (a plastic catch).  The actual
    energy drift counts what the catch took; the integration alone still conserves it."""
    model, sol = two_link
    rates = np.asarray(sol.params) * (1 + 1e-3)
    m = verify_gait(model, "continuous", rates, None, strides=1)
    failed = violations(m)
    assert m["catch_speed"] > 1e-3 and any(v.startswith("catch speed") for v in failed)
    r = stride_map(model, initial_state(model, rates))
    e0, lost = float(r.energy_start), float(r.energy_lost)
    assert lost > 1e-6 * abs(e0)
    assert m["energy_drift"] >= lost / abs(e0) > 1e-9  # reported as a drift, too
    assert float(r.energy_drift) <= 1e-9 * abs(e0)  # E + lost along the stride
    end = abs(float(r.energy) + lost - e0)
    assert float(r.energy_drift) >= end  # the end state is one of the steps measured


def test_less_energy_misses_and_says_so(two_link):
    model, sol = two_link
    rates = np.asarray(sol.params) * (1 - 1e-3)
    m = verify_gait(model, "continuous", rates, None, strides=1)
    assert m["stride_failure"] == "stride 1 missed the handhold"
    assert violations(m)[0] == "stride 1 missed the handhold"
    assert not np.isfinite(m["catch_speed"])  # no catch: NaN, which fails too


def test_massless_arm_gait_verifies():
    """Rigid body: the new arm is placed by the published rule (the shoulder at rest); its
    radial speed is the catch speed, and there are no hands to rise."""
    model = jb.get_model("rigid-body")
    sol = jb.solve(model, "continuous", RIGID, fix_rates=(0,))
    m = verify_gait(model, "continuous", np.asarray(sol.params), None, strides=2)
    assert violations(m) == [] and m["max_hand_height"] == 0.0
    assert m["catch_speed"] <= 1e-8 and m["periodicity_error"] <= 1e-8


def test_strides_must_be_positive(two_link):
    model, sol = two_link
    with pytest.raises(ValueError, match="at least one stride"):
        verify_gait(model, "continuous", np.asarray(sol.params), None, strides=0)


def test_release_side_follows_the_shooting_rule():
    """The shooting problem releases where theta_1 rises through +theta_rel, whichever way
    the gait starts; `release_side` = +1 simulates that, 0 the stride's own direction (a
    backward start releases at -theta_rel: the mirror image of the forward stride)."""
    from jaxbrach.stride.map import StrideSettings

    model = jb.point_mass_model()
    rel = math.radians(45.0)

    def run(rate, side):
        s = StrideSettings(release_side=side)
        r = stride_map(model, np.asarray([0.0, rate]), ricochet=True, release=rel, settings=s)
        assert int(r.status) == 0 and bool(r.caught)
        return float(r.stride_length), float(r.catch_time)

    forward = run(7.0, 0.0)
    assert run(7.0, 1.0) == forward  # forward: the same rule
    back = run(-7.0, 0.0)
    assert back[0] == pytest.approx(-forward[0], abs=1e-12) and back[1] == forward[1]
    fixed = run(-7.0, 1.0)  # back through the vertical first, then released at +45 deg
    assert abs(fixed[0] - back[0]) > 0.1 and abs(fixed[1] - back[1]) > 0.05


def _runs(errors, missed_at=None):
    """Synthetic strides (`Simulation.strides`): every catch clean, the given periodicity
    errors, stride `missed_at` (1-based) and those with error None misses."""
    from jaxbrach.stride.simulation import Simulation

    def one(k, e):
        miss = k == missed_at or e is None
        return {
            "energy": 10.0, "energy_lost": 0.0, "energy_drift": 1e-12, "status": "successful",
            "catch_speed": math.nan if miss else 1e-12, "catch_height": 0.0,
            "catch_time": 0.6, "stride_length": 0.8, "stride_time": 1.2, "clearance": 0.0,
            "periodicity_error": math.inf if miss else e, "missed": miss, "caught": not miss,
            "fell": False,
        }  # fmt: skip

    strides = [one(k, e) for k, e in enumerate(errors, start=1)]
    return Simulation(strides, "periodic", True, np.zeros(4), energy0=10.0)


def test_a_late_failure_after_amplified_round_off_is_the_gaits_instability():
    """Stride k starts where stride k-1 ended: an unstable gait amplifies the round-off
    until a stride misses.  After a clean stride 1 and a 1000-fold growth that is a
    divergence (the gait verifies over the strides before it); without the growth, or at
    stride 2, the miss is the gait's."""
    from jaxbrach.judge.verify import _measure

    m = _measure(_runs([1e-11, 1e-8, None], missed_at=3), 3)
    assert violations(m) == [] and m["stride_failure"] is None
    assert m["verified_strides"] == 2 and m["periodicity_error"] == 1e-8
    assert m["divergence"]["stride"] == 3
    assert m["divergence"]["what"] == "stride 3 missed the handhold"
    assert m["divergence"]["growth_per_stride"] == pytest.approx(1e3)
    four = _measure(_runs([1e-11, 1e-9, 1e-7, None], missed_at=4), 4)
    assert four["divergence"]["growth_per_stride"] == pytest.approx(100.0)  # per stride
    for errors, at in (([1e-11, 5e-11, None], 3), ([1e-11, None, None], 2)):
        m = _measure(_runs(errors, missed_at=at), 3)
        assert m["divergence"] is None and m["verified_strides"] == at - 1
        assert violations(m)[0] == f"stride {at} missed the handhold"
    m = _measure(_runs([1e-11, 1e-8, 1e-7]), 3)  # every stride clean
    assert m["divergence"] is None and m["verified_strides"] == 3 and violations(m) == []


def test_a_second_stride_off_only_by_amplified_round_off_is_the_gaits_instability():
    """A gait that multiplies deviations ~3e4-fold a stride (the five-link continuous gait
    at the zero-flight end of a ricochet family) cannot pass the 1e-6 periodicity bar at
    stride 2 after a 2e-9 stride 1: where stride 2 caught but ended off by >= 100x stride
    1's error, failing no other check by more than that, the gait verifies over stride 1
    and the divergence says so; a stride 2 that misses, whose error grew less, or whose
    energy is off by more, is the gait's failure."""
    from jaxbrach.judge.verify import _measure

    m = _measure(_runs([2e-9, 5e-5, None], missed_at=3), 3)
    assert violations(m) == [] and m["verified_strides"] == 1
    assert m["periodicity_error"] == 2e-9
    assert m["divergence"]["stride"] == 2
    assert m["divergence"]["what"] == "periodicity error 5e-05 (allowed 1e-06)"
    assert m["divergence"]["growth_per_stride"] == pytest.approx(2.5e4)
    weak = _measure(_runs([5e-7, 2e-6, None], missed_at=3), 3)  # grew 4-fold only
    assert weak["divergence"] is None and weak["verified_strides"] == 1
    assert violations(weak)[0] == "stride 3 missed the handhold"
    miss = _measure(_runs([2e-9, None, None], missed_at=2), 3)
    assert miss["divergence"] is None and violations(miss)[0] == "stride 2 missed the handhold"
    # its start off by ~the deviation, stride 2's energy check fails by about as much: still
    # the amplification; by far more than its deviation, the gait's
    for drift, amplified in ((1.2e-8, True), (0.5, False)):
        sim = _runs([2e-9, 5e-5, None], missed_at=3)
        sim.strides[1]["energy_drift"] = drift  # J, of 10 J: 1.2e-9 or 0.05 relative
        m = _measure(sim, 3)
        assert (m["divergence"] is not None) == amplified and (violations(m) == []) == amplified


def test_a_swing_back_before_the_catch_is_no_miss():
    """The stride map flags `missed` when the support link swings back through the vertical
    before a catch (a later swing may still catch): a stride that then catches, cleanly and
    periodically, is no failure; one that never catches is."""
    from jaxbrach.judge.verify import _measure

    sim = _runs([1e-11, 1e-11])
    sim.strides[0]["missed"] = True  # swung back, then caught (caught stays True)
    assert sim.strides[0]["caught"]
    m = _measure(sim, 2)
    assert violations(m) == [] and m["verified_strides"] == 2
    sim.strides[0]["caught"] = False
    sim.strides[0]["catch_speed"] = math.nan
    assert violations(_measure(sim, 2))[0] == "stride 1 missed the handhold"


def test_the_unstable_continuous_three_link_gait_verifies_until_it_diverges():
    """The continuous three-link gait found by continuation (issue 12) is strongly
    unstable: its round-off grows a few hundred times per stride, so stride 3 misses the
    handhold.  Strides 1 and 2 pass every check; the miss is reported as a divergence."""
    model = jb.three_link()
    sol = jb.solve(model, "continuous", [14.463565, -26.091521, -36.981015])
    assert bool(sol.converged) and float(sol.residual_max) <= 1e-10
    m = verify_gait(model, "continuous", np.asarray(sol.params), None, strides=3)
    assert violations({**m, "residual": float(sol.residual_max)}) == []
    assert m["verified_strides"] == 2 and m["divergence"]["stride"] == 3
    assert 50 < m["divergence"]["growth_per_stride"] < 5000
    assert m["state_errors"][0] <= 1e-10 and m["catch_speed"] <= 1e-8


CROSSING_2 = [-0.816173, 11.390544]  # a two-link continuous gait at the 2nd zero of theta_1's rate


def test_a_crossing_two_gait_verifies_on_the_stride_map_its_catch_located():
    """The stride map catches at the hand's first peak at the ceiling, which is a
    crossing-k gait's catch too: a two-link continuous gait whose section is the second
    zero of theta_1's rate (found by `search` with crossing 2) verifies there, the catch
    located at the solved section time."""
    model, gait = jb.two_link(), jb.Gait("continuous", crossing=2)
    sol = jb.solve(model, gait, CROSSING_2)
    assert bool(sol.converged)
    rep = jb.report(sol, strides=2)
    assert rep["verified"] and rep["verified_on"] == "stride map"
    for t in rep["catch_times"]:
        assert t == pytest.approx(float(sol.half.t_section), abs=1e-8)
    assert max(rep["periodicity_errors"]) <= 1e-8


def test_a_crossing_two_gait_the_stride_map_fails_falls_back_to_the_reconstruction(monkeypatch):
    """Where the stride map's run of a crossing > 1 gait fails a check (its swing recrosses
    the vertical after the catch, say), the sampled reconstruction verifies it, and
    `verified_on` says why, with what the stride map reported."""
    import jaxbrach.judge.verify as verify

    model, gait = jb.two_link(), jb.Gait("continuous", crossing=2)
    sol = jb.solve(model, gait, CROSSING_2)
    real = verify.verify_gait

    def missing(*args, **kwargs):
        return {**real(*args, **kwargs), "stride_failure": "stride 1 missed the handhold"}

    monkeypatch.setattr(verify, "verify_gait", missing)
    m = verify.verification(model, gait, sol, strides=2)
    assert m["verified_on"].startswith("crossing 2: the stride map follows the first")
    assert m["verified_on"].endswith("(on the stride map: stride 1 missed the handhold)")
    assert violations({**m, "residual": float(sol.residual_max)}) == []


def test_a_crossing_two_root_that_touches_the_ceiling_earlier_is_said_so():
    """The mirror of the two-link gait (3.5606, 10.196) solves as a crossing-2 gait too: its
    hand is at the ceiling at rest at the first zero of theta_1's rate (the crossing-1
    section, t = 0.442 s) and swings on to a second symmetric section at 1.327 s.  The
    stride map catches at the first touch, so the verification says so and verifies the
    crossing-2 reading on the reconstruction."""
    from jaxbrach.judge.verify import verification

    model, gait = jb.two_link(), jb.Gait("continuous", crossing=2)
    sol = jb.solve(model, gait, [-3.56058, -10.196])
    assert bool(sol.converged) and float(sol.half.t_section) > 1.3
    m = verification(model, gait, sol, strides=1)
    assert (
        "at the ceiling at rest at t = 0.442225 s, before the section at 1.32667"
        in (m["verified_on"])
    )


def test_a_gait_released_by_rate_is_not_run_on_the_stride_map_by_its_params():
    """`stride_map_first` reads a ricochet root's last parameter as theta_rel; a root
    released by rate carries a rate there, so it declines (None), and the reconstruction's
    `verified_on` says why."""
    from jaxbrach.judge.verify import on_reconstruction, stride_map_first

    gait = jb.Gait("ricochet", crossing=2, release_on="rate")
    assert stride_map_first(jb.two_link(), gait, [1.0, 2.0, 0.5], 1, 0.0, 1.0) is None
    assert on_reconstruction(gait, None).startswith("crossing 2: the stride map follows")
    assert on_reconstruction(jb.Gait("ricochet", release_on="rate"), None).startswith(
        "released by rate"
    )
    tried = on_reconstruction(gait, {"verified_on": "a miss"})
    assert tried.endswith("(on the stride map: a miss)")
