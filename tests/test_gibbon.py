"""Gibbon-likeness (issue 17), calibrated on the publication's own labels.

The publication calls its two-link gaits of Figs. 6 and 7 and its five-link gait of Fig. 14
gibbon-like and the crossing-2 two-link gait of Fig. 8 "a somewhat wild non-gibbon-like
solution".  Each is solved here from its published starting point (docs/published-gaits.md;
jb.solve) and judged.  The published numbers do not say which gait Fig. 7 shows; both
candidates are tested: the second two-link continuous gait (3.5606, 10.196) and a member of
Fig. 6's ricochet family (45 deg).
The publication's second, non-gibbon-like five-link gait at 22.3 deg is not available yet
(the homotopy issue looks for it): it is not tested.  The five-link search of the issue
(`search five-link --gait ricochet --release 22.3 --box 5:20,-10:5,0:15,-10:5,-15:0 --grid
4000`) found, besides Fig. 14's gait, ones with 40-54 rad/s rates, 287 J and 7.5 m strides:
two of them (rates printed by that search) must not be gibbon-like.
"""

import copy
import math

import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach.gait.gaits import Gait
from jaxbrach.judge.descriptors import FORWARD_MIN_STRIDE, gait_descriptors, motion
from jaxbrach.judge.gibbon import CRITERIA, gibbon_likeness, judge_stride
from jaxbrach.reproduce.published import published_rates
from jaxbrach.stride.reconstruct import simulate_strides

# name: (model, gait, crossing, starting rates, release in degrees)
CASES = {
    "fig6": ("two-link", "continuous", 1, tuple(published_rates("two-link", "continuous")), None),
    "fig7_continuous": ("two-link", "continuous", 1, (3.5606, 10.196), None),
    "fig7_ricochet": ("two-link", "ricochet", 1, (2.4477, 11.361), 45.0),
    "fig8": ("two-link", "continuous", 2, (-6.5333, 15.2405), None),  # the forward member
    "fig8_mirror": ("two-link", "continuous", 2, (6.5333, -15.2405), None),
    "fig14": ("five-link", "ricochet", 1, (13.7, -2.48, 7.93, -1.70, -5.64), 22.3),
    "search_287J": (
        "five-link", "ricochet", 1,
        (6.595186411, 44.26173029, 7.991313817, -13.59593891, -17.98557873), 22.3,
    ),
    "search_54": (
        "five-link", "ricochet", 1,
        (39.56555535, -54.10433151, -9.056139451, 26.87904187, 6.679511871), 22.3,
    ),
}  # fmt: skip
GIBBON_LIKE = ("fig6", "fig7_continuous", "fig7_ricochet", "fig14")


@pytest.fixture(scope="module")
def gaits():
    """Every case solved once, one stride simulated and judged."""
    out = {}
    for name, (model_name, kind, crossing, rates, release) in CASES.items():
        model, gait = jb.get_model(model_name), Gait(kind, crossing=crossing)
        sol = jb.solve(model, gait, list(rates), release_deg=release)
        assert sol.converged, name
        half = sol.half
        rec = simulate_strides(
            model, gait, np.asarray(sol.params), half.t_release, half.t_section, strides=1
        )
        out[name] = (model, gait, sol, rec, judge_stride(model, gait, rec))
    return out


@pytest.mark.parametrize("name", GIBBON_LIKE)
def test_the_publications_gibbon_like_gaits_are_gibbon_like(gaits, name):
    *_, judged = gaits[name]
    assert judged["gibbon_like"], judged["because"]
    assert judged["because"] == [] and 0.5 <= judged["gibbon_score"] <= 1.0
    d = judged["descriptors"]
    assert d["progress"] and d["direction"] == "forward" and not d["turns_over"]
    assert d["hand_behind"] < 1e-3 and d["com_backward"] < 1e-6  # no swing back


def test_fig8_is_not_gibbon_like_and_says_why(gaits):
    *_, rec, judged = gaits["fig8"]
    assert not judged["gibbon_like"] and judged["gibbon_score"] < 0.5
    # the body swings back most of a stride, the support arm reverses, an arm windmills
    # around the shoulder, the swing hand passes behind the support hand, the hands and the
    # body rise above the ceiling, and the stride lasts ~3x a gibbon's
    for name in ("com_backward", "link_sweep", "shoulder_angle", "hand_path", "period"):
        assert name in judged["because"], judged["because"]
    assert "below_ceiling" in judged["because"] and "hands_below_ceiling" in judged["because"]
    d = judged["descriptors"]
    assert d["support_reversals"] == 2 and d["com_backward_fraction"] > 0.9
    assert d["stride_length"] == pytest.approx(1.2103998858750669, rel=1e-8)
    assert d["period"] == pytest.approx(rec.stride_period) and d["period"] > 2.5
    assert d["max_hand_height"] > 0.5 and d["turns_over"]


def test_the_issues_five_link_search_gaits_are_not_gibbon_like(gaits):
    """The 287 J, 7.5 m gait and the 54 rad/s gait of the issue's search."""
    big = gaits["search_287J"][-1]
    assert not big["gibbon_like"]
    d = big["descriptors"]
    assert d["energy"] == pytest.approx(287.6, abs=0.1) and d["stride_length"] > 7.5
    assert {"stride_length", "speed", "energy", "peak_rate"} <= set(big["because"])
    fast = gaits["search_54"][-1]
    assert not fast["gibbon_like"]
    assert fast["descriptors"]["peak_rate"] > 50
    assert {"peak_rate", "elbow_bend"} <= set(fast["because"])  # a full-turn elbow
    fig14 = gaits["fig14"][-1]
    assert fig14["gibbon_score"] > max(big["gibbon_score"], fast["gibbon_score"])


def test_fig14_descriptors_in_physical_units(gaits):
    model, gait, sol, rec, judged = gaits["fig14"]
    d = judged["descriptors"]
    assert d["period"] == pytest.approx(2 * float(sol.half.t_section), rel=1e-12)
    assert d["stride_length"] == pytest.approx(rec.stride_length, rel=1e-12)
    flight = 2 * float(sol.half.t_section - sol.half.t_release)
    assert d["flight_fraction"] == pytest.approx(flight / d["period"], rel=1e-9)
    # the mid-swing rate of the support forearm is the largest of Fig. 14's rates
    assert d["peak_rate"] >= abs(float(sol.params[0])) - 1e-9
    assert set(d["joint_ranges_deg"]) == {"support elbow", "swing elbow", "shoulder", "torso"}
    assert 5 < d["elbow_bend_max_deg"] < 90 and d["torso_swing_max_deg"] < 30
    # hand over hand, each arm link turns half a circle a stride
    np.testing.assert_allclose(d["link_sweep_deg"][:4], 180.0, atol=3.0)
    assert d["body_clearance"] > 0.1 and abs(d["max_hand_height"]) < 1e-9


def test_a_mirror_image_is_judged_the_same(gaits):
    """All rates negated: the same gait travelling the other way (stride < 0)."""
    fwd, back = gaits["fig8"][-1], gaits["fig8_mirror"][-1]
    a, b = fwd["descriptors"], back["descriptors"]
    assert b["direction"] == "backward" and b["progress"]
    assert b["stride_length"] == pytest.approx(-a["stride_length"], rel=1e-9)
    same = ("period", "peak_rate", "com_backward_fraction", "hand_behind", "link_sweep_max_deg")
    for key in same:
        assert b[key] == pytest.approx(a[key], rel=1e-6, abs=1e-9), key
    assert back["because"] == fwd["because"]
    assert back["gibbon_score"] == pytest.approx(fwd["gibbon_score"], rel=1e-6)


@pytest.mark.parametrize(
    "length, progress, direction",
    [
        (None, False, "none"),
        (float("nan"), False, "none"),
        (0.0, False, "none"),
        (FORWARD_MIN_STRIDE, False, "none"),
        (-FORWARD_MIN_STRIDE, False, "none"),
        (1.001 * FORWARD_MIN_STRIDE, True, "forward"),
        (-1.001 * FORWARD_MIN_STRIDE, True, "backward"),
        (0.5, True, "forward"),
        (-0.5, True, "backward"),
    ],
)
def test_progress_and_direction_are_separate_facts(length, progress, direction):
    assert motion(length) == (progress, direction)


def test_a_criterion_fails_exactly_at_its_threshold_and_the_score_is_continuous(gaits):
    base = gaits["fig14"][-1]["descriptors"]
    limit = CRITERIA["peak_rate"].limits
    scores = []
    for rate in (0.999 * limit, 1.001 * limit):
        d = dict(base, peak_rate=rate)
        j = gibbon_likeness(d)
        scores.append(j["score"])
        assert j["gibbon_like"] == (rate <= limit)
        assert j["because"] == ([] if rate <= limit else ["peak_rate"])
        assert j["criteria"]["peak_rate"]["deviation"] == pytest.approx(rate / limit)
    assert scores[0] >= 0.5 > scores[1] and scores[0] - scores[1] < 0.01
    # a stride of no progress fails `progress` and `stride_length`
    j = gibbon_likeness(dict(base, stride_length=0.0))
    assert {"progress", "stride_length"} <= set(j["because"]) and j["score"] == 0.0


def test_thresholds_scale_with_the_body(gaits):
    """Froude scaling: a body twice the size has twice the stride limits and sqrt(2) x the
    period limits; its rate limit is sqrt(2) x smaller."""
    d = copy.deepcopy(gaits["fig14"][-1]["descriptors"])
    small, big = gibbon_likeness(d), gibbon_likeness(dict(d, arm_reach=2 * d["arm_reach"]))
    assert small["criteria"]["stride_length"]["limit"] == "0.3..3 m"
    assert big["criteria"]["stride_length"]["limit"] == "0.6..6 m"
    ratio = big["criteria"]["peak_rate"]["deviation"] / small["criteria"]["peak_rate"]["deviation"]
    assert ratio == pytest.approx(math.sqrt(2))


def test_a_model_without_elbows_or_torso_skips_those_criteria(gaits):
    two = gaits["fig6"][-1]
    for name in ("elbow_bend", "torso_swing"):
        c = two["gibbon_criteria"][name]
        assert c["value"] is None and c["passed"] and not c["applies"]
    five = gaits["fig14"][-1]
    assert all(c["applies"] for c in five["gibbon_criteria"].values())


def test_descriptors_need_the_records_angles(gaits):
    model, gait, _, rec, _ = gaits["fig6"]
    bare = copy.copy(rec)
    bare.angles = None
    with pytest.raises(ValueError, match="angles"):
        gait_descriptors(model, gait, bare)


def test_a_search_reports_the_forward_member_with_its_judgement(gaits):
    """A search's root at the backward member of Fig. 8 (what the mirror merge kept in the
    issue) is reported by its forward member, with descriptors and the judgement (the
    search's per-root entry, on a one-row batch of the solved root)."""
    from types import SimpleNamespace

    from jaxbrach.searcher.classify import has_mirror
    from jaxbrach.searcher.run import _entry

    model, gait, sol, *_ = gaits["fig8_mirror"]
    half = sol.half
    batch = SimpleNamespace(
        params=np.asarray(sol.params)[None],
        residual=np.array([float(sol.residual_max)]),
        t_release=np.array([float(half.t_release)]),
        t_section=np.array([float(half.t_section)]),
    )
    s = _entry(model, gait, batch, 0, None, 3)
    assert np.asarray(sol.params)[0] > 0  # the root found travels backward ...
    np.testing.assert_allclose(s["rates"], -np.asarray(sol.params), rtol=1e-12)  # ... reported
    assert s["stride_length"] > 1.2 and s["direction"] == "forward" and s["forward"]
    assert s["progress"] and s["count"] == 3
    assert not s["gibbon_like"] and "com_backward" in s["because"] and s["gibbon_score"] < 0.5
    assert s["descriptors"]["support_reversals"] == 2 == s["turns"]
    # a ricochet released at an angle has its mirror in another problem: kept as found
    assert has_mirror(gait) and has_mirror(Gait("ricochet", release_on="rate"))
    assert not has_mirror(Gait("ricochet"))


def test_solve_reports_and_reproduce_rows_carry_the_label(gaits):
    from jaxbrach.reproduce.run import format_table, gibbon_columns

    model, gait, sol, *_ = gaits["fig6"]
    report = jb.solution_report(model, gait, sol, strides=1)
    assert report["gibbon_like"] and report["because"] == []
    assert report["descriptors"]["stride_length"] == pytest.approx(report["stride_length"])
    row = {
        "model": "two-link", "gait": "continuous", "release_deg": None, "digits_matched": 13,
        "residual": 1e-15, "energy_drift": 1e-12, "catch_speed": 1e-13, "stride_period": 0.86,
        "stride_length": 0.67, "seconds": 1.0, "ok": True, "published_text": ["1.55"],
        "rates": [1.55, 11.7], **gibbon_columns(report),
    }  # fmt: skip
    bad = dict(row, gibbon_like=False, gibbon_score=0.04, because=["period", "hand_path"])
    text = format_table({"rows": [row, bad]})
    assert f"yes {report['gibbon_score']:.2f}" in text and "no 0.04" in text
    assert "not gibbon-like: period, hand_path" in text


def test_gallery_sorts_by_score_and_writes_the_criteria(gaits, tmp_path):
    from jaxbrach.viz import criteria_lines, plot_gallery
    from jaxbrach.viz.gallery import ranked

    entries = []
    for name in ("search_54", "fig14"):
        model, gait, _, rec, judged = gaits[name]
        entries.append((name, model, rec, judged))
    assert [e[0] for e in ranked(entries)] == ["fig14", "search_54"]
    lines = criteria_lines(entries[0][3])
    assert lines[0][0].startswith("not gibbon-like") and not lines[0][1]
    assert any(t.startswith("NO peak_rate") and not ok for t, ok in lines)
    assert len(lines) == 1 + len(CRITERIA)  # every criterion applies to the five-link model
    out = plot_gallery(entries, tmp_path / "gallery.png", title="test")
    with open(out, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
