"""Shooting: published gaits, symmetry conditions, exact Jacobians, result codes, strides."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.gait.gaits import Gait
from jaxbrach.gait.shooting import half_stride
from jaxbrach.gait.symmetry import condition_labels, section_label
from jaxbrach.hybrid.phases import Integrator
from jaxbrach.reproduce.published import PUBLISHED, published_rates
from jaxbrach.solver.solve import RESULTS, Newton, jacobian, solve

# docs/physics.md, "Sections and conditions"
TABLE = {
    "rigid-body": ["θ2 = 0"],
    "two-link": ["θ1 + θ2 = π", "θ̇1 = θ̇2"],
    "three-link": ["θ1 + θ2 = π", "θ̇1 = θ̇2", "θ3 = 0"],
    "five-link": ["θ1 + θ4 = π", "θ2 + θ3 = π", "θ̇1 = θ̇4", "θ̇2 = θ̇3", "θ5 = 0"],
    "point-mass": [],
}


@pytest.mark.parametrize("name", list(TABLE))
def test_conditions_from_symmetry_match_table(name):
    model = jb.get_model(name)
    assert sorted(condition_labels(model)) == sorted(TABLE[name])
    # continuous-contact section: theta1 rate for one-link support arms (docs/physics.md table)
    assert section_label(model, "continuous") == (
        "θ̇1 = 0" if name != "five-link" else "ẏ_shoulder = 0 (swing)"
    )


@pytest.mark.parametrize("pub", PUBLISHED, ids=lambda p: f"{p.model}-{p.gait}")
def test_published_gait_reproduced(pub, reproduced):
    _, row, model, gait, report = reproduced[(pub.model, pub.gait)]
    assert row["converged"], report["result"]
    assert row["residual"] <= 1e-10
    found = np.array(row["rates"])
    published = np.array(pub.values)
    if pub.model == "point-mass":
        cf = row["closed_form"]
        assert report["section_time"] == pytest.approx(cf["section_time"], rel=1e-11)
        assert report["stride_length"] == pytest.approx(cf["stride_length"], rel=1e-11)
        assert report["energy"] == pytest.approx(cf["energy"], rel=1e-12)
    elif pub.model == "three-link":  # the published digits are ~1e-6 from the root
        np.testing.assert_allclose(found, published, rtol=2e-6)
        assert not np.allclose(found, published, rtol=1e-9, atol=0)
    elif pub.model == "five-link":  # a rough reading: 3 digits
        np.testing.assert_allclose(found, published, rtol=5e-3, atol=0.006)
    else:  # to the printed digits (half a unit of the last printed place, plus noise)
        for x, text in zip(found, pub.rates):
            decimals = len(text.split(".")[1]) if "." in text else 0
            assert abs(x - float(text)) <= 0.5 * 10.0**-decimals + 1e-12, (x, text)
    # tighter tolerances give the same digits (convergence test)
    assert row["converged_digits"] >= (10 if pub.model != "five-link" else 9)


@pytest.mark.parametrize("pub", PUBLISHED, ids=lambda p: f"{p.model}-{p.gait}")
def test_reconstructed_stride(pub, reproduced):
    """Energy, zero-speed catch, ceiling and periodicity over 3 simulated strides."""
    _, row, model, gait, report = reproduced[(pub.model, pub.gait)]
    assert report["energy_drift"] <= 1e-9
    assert report["catch_speed"] <= 1e-8
    assert report["catch_height"] <= 1e-9
    assert report["max_hand_height"] <= 1e-9
    assert report["strides_simulated"] == 3
    errs = report["periodicity_errors"]
    assert len(errs) == 3 and max(errs) <= 1e-6
    assert report["stride_length"] > 0.1 and report["stride_period"] > 0


def two_link_cc():
    return jb.two_link(), Gait("continuous"), jnp.asarray(published_rates("two-link", "continuous"))


def test_jacobian_fwd_rev_fd():
    """jacfwd (ForwardMode) vs jacrev (the default integrator, whose adjoint `jacobian`
    switches to RecursiveCheckpointAdjoint) vs central differences, all including the
    event-time terms; off-root to make those terms matter.  The ricochet case (the release
    event, flight, a named parameter among the unknowns) is
    test_problem.test_unknowns_may_be_named_parameters_and_the_problem_need_not_be_square,
    on the three-link model."""
    model, gait, p = two_link_cc()
    p = p * (1 + 1e-3)
    J_fwd = np.asarray(jacobian(model, gait, p))
    J_rev = np.asarray(jacobian(model, gait, p, mode="rev"))
    f = jax.jit(lambda q: jb.residual(model, gait, q, Integrator())[0])
    h = 1e-6
    J_fd = np.stack(
        [
            (np.asarray(f(p.at[i].add(h))) - np.asarray(f(p.at[i].add(-h)))) / (2 * h)
            for i in range(p.size)
        ],
        axis=1,
    )
    scale = np.max(np.abs(J_fwd))
    np.testing.assert_allclose(J_rev, J_fwd, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(J_fd, J_fwd, rtol=0, atol=1e-6 * scale)
    # (without the event-time term the Jacobian is off by O(1e-2), far outside the
    # finite-difference agreement asserted above)
    assert np.all(np.isfinite(J_fwd))


def test_direct_adjoint_refused():
    with pytest.raises(ValueError, match="DirectAdjoint"):
        Integrator(adjoint=diffrax.DirectAdjoint())


def test_result_codes():
    model = jb.three_link()
    # too slow to ever reach a 60 degree release
    sol = solve(model, "ricochet", [0.5, 0.5, 0.5], release_deg=60.0)
    assert sol.result == RESULTS.no_release and not bool(sol.converged)
    # at rest: theta1 never crosses zero, so the section is never reached
    two = jb.two_link()
    hs = half_stride(two, Gait("continuous"), jnp.zeros(2), Integrator())
    assert hs.status == RESULTS.no_section
    # one Newton step from a rough guess is not enough
    sol = solve(two, "continuous", [1.6, 11.0], newton=Newton(max_steps=1))
    assert sol.result == RESULTS.newton_failed
    # at rest the section is never reached: the same code as the search gives, not a
    # meaningless residual driven to zero
    assert solve(two, "continuous", [0.0, 0.0]).result_name == "no_section"
    # from a rough guess Newton finds the other low-energy two-link gait (3.5606, 10.1960)
    sol = solve(two, "continuous", [3.4, 10.4])
    assert bool(sol.converged), sol.result_name
    assert float(sol.residual_max) <= 1e-10
    assert float(np.max(np.abs(np.asarray(sol.residual)))) <= 1e-10
    np.testing.assert_allclose(np.asarray(sol.params)[:2], [3.5606, 10.1960], atol=1e-4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(rates=[1.0, 2.0]), "needs 3 rates"),
        (dict(rates=[1.0, float("nan"), 2.0]), "finite"),
        (dict(rates=[1.0, 2.0, 3.0], release_deg=200.0), r"\(0, 180\)"),
        (dict(rates=[1.0, 2.0, 3.0], release_deg=0.0), r"\(0, 180\)"),
        (dict(rates=[1.0, 2.0, 3.0], release_deg=20.0, free_release=True), "family"),
        (dict(rates=[1.0, 2.0, 3.0], release_deg=20.0, fix_rates=[0]), "free 1 more"),
    ],
)
def test_bad_input_api(kwargs, match):
    rates = kwargs.pop("rates")
    with pytest.raises(ValueError, match=match):
        solve(jb.three_link(), "ricochet", rates, **kwargs)


def test_gait_validation():
    with pytest.raises(ValueError, match="unknown gait"):
        Gait("hopping")
    with pytest.raises(ValueError, match="crossing"):
        Gait("continuous", crossing=0)


def test_two_link_later_crossings():
    """The k-th crossing is a later section: chained events, alternating direction.  Without
    a release, the crossing-1 gait keeps swinging symmetrically, so its rates also satisfy the
    conditions at the 2nd and 3rd crossings, at 3x and 5x the section time."""
    model = jb.two_link()
    s1 = solve(model, Gait("continuous", 1), [1.55, 11.7])
    s2 = solve(model, Gait("continuous", 2), [1.55, 11.7])
    s3 = solve(model, Gait("continuous", 3), [1.55, 11.7])
    t1, t2, t3 = (float(s.half.t_section) for s in (s1, s2, s3))
    assert t2 == pytest.approx(3 * t1, rel=1e-9) and t3 == pytest.approx(5 * t1, rel=1e-9)
    assert bool(s2.converged) and float(s2.residual_max) <= 1e-10


@pytest.mark.parametrize("case", ["two-link-continuous", "three-link-ricochet"])
def test_second_half_is_the_mirror_of_the_first(case, reproduced):
    """Rebuild the second half of the stride by S∘M (mirror + time reversal + hand swap) and
    compare it with direct integration past the section."""
    from jaxbrach.gait.symmetry import apply_sm, wrap
    from jaxbrach.hybrid.phases import Integrator, run_to_time

    model_name, gait_name = case.split("-link-")
    pub, row, model, gait, report = reproduced[(model_name + "-link", gait_name)]
    sol = solve(model, gait, row["rates"], release_deg=pub.release_deg, fix_rates=pub.fix_rates)
    n, ts = model.n, float(sol.half.t_section)
    y = sol.half.y_section
    tight = Integrator(rtol=1e-13, atol=1e-13)
    free = gait.ricochet
    s = 0.5 * (ts - float(sol.half.t_release)) if free else 0.1
    back = run_to_time(model, free, y, ts, ts - s, tight).ys[-1]
    if free:  # flight: mirror positions about the apex shoulder, reverse the vertical speed
        fwd = run_to_time(model, True, y, ts, ts + s, tight).ys[-1]
        th, dth = apply_sm(model, back[2 : n + 2], back[n + 4 :])
        x_c = float(y[0])
        want = np.concatenate([[2 * x_c - back[0], back[1]], th, [back[n + 2], -back[n + 3]], dth])
    else:  # continuous: after the section the other hand holds (relabelled state)
        th0, dth0 = apply_sm(model, y[:n], y[n:])  # S∘M leaves the section state fixed
        np.testing.assert_allclose(np.concatenate([th0, dth0]), y, atol=1e-9)
        th_s, dth_s = apply_sm(model, -y[:n], y[n:])  # S alone: the new hand's labels
        y_new = jnp.concatenate([th_s, dth_s])
        fwd = run_to_time(model, False, y_new, ts, ts + s, tight).ys[-1]
        # in the new hand's labels the second half is M of the first, time reversed
        # (equivalently S∘M in the old labels, since S is an involution)
        want = np.concatenate([np.asarray(wrap(-back[:n])), back[n:]])
    got = np.asarray(fwd).copy()
    k = 2 if free else 0
    got[k : k + n] = np.asarray(wrap(got[k : k + n]))
    np.testing.assert_allclose(got, want, atol=1e-8)


def test_reproduce_table_lists_every_gait(reproduced):
    from jaxbrach.reproduce.run import format_table, ok

    rows = []
    for pub, row, *_ in reproduced.values():
        rows.append(dict(row, ok=ok(row)))
        assert rows[-1]["ok"], row
    text = format_table({"rows": rows})
    for pub, *_ in reproduced.values():
        assert ", ".join(pub.rates) in text
    assert "FAILED" not in text


def test_reproduce_writes_figures(reproduced, tmp_path):
    """reproduce --out: snapshots of every gait, the five-link animation, a summary page."""
    from jaxbrach.reproduce.run import write_figures

    solved = [
        (pub, model, gait, report)
        for (pub, _, model, gait, report) in (
            reproduced[("two-link", "continuous")],
            reproduced[("five-link", "ricochet")],
        )
    ]
    files = write_figures(str(tmp_path), solved)
    names = sorted(p.rsplit("/", 1)[-1] for p in files)
    assert names == [
        "five-link-ricochet-hand.png",
        "five-link-ricochet.gif",
        "five-link-ricochet.png",
        "summary.png",
        "two-link-continuous.png",
    ]
    for f in files:
        assert (tmp_path / f.rsplit("/", 1)[-1]).stat().st_size > 10_000
