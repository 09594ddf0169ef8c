"""Pictures of simulated strides: files are written, look non-blank, and show the simulated
states (poses at sample times are the recorded ones; the hand meets its hold flat)."""

import matplotlib.image as mpimg
import numpy as np
import pytest

import jaxbrach as jb
from jaxbrach import viz as _plot
from jaxbrach.gait.gaits import Gait
from jaxbrach.solver.solve import solve
from jaxbrach.stride.reconstruct import FLIGHT, simulate_strides

from .pictures import assert_picture


def _record(model, gait, guess, release_deg=None):
    s = solve(model, gait, guess, release_deg=release_deg)
    assert s.converged
    rec = simulate_strides(
        model, gait, s.params, s.half.t_release, s.half.t_section, strides=2, samples=33
    )
    return model, rec


@pytest.fixture(scope="module")
def cases():
    return {
        "two-link continuous": _record(jb.two_link(), Gait("continuous"), [1.55, 11.7]),
        "three-link ricochet": _record(
            jb.three_link(), Gait("ricochet"), [9.99, 3.50, -6.92], release_deg=20
        ),
    }


CASES = ["two-link continuous", "three-link ricochet"]


def _check_png(path, min_w=300, min_h=200):
    img = mpimg.imread(path)
    h, w = img.shape[:2]
    assert w >= min_w and h >= min_h, (w, h)
    assert w <= 4000 and h <= 4000, (w, h)
    assert float(np.std(img[..., :3])) > 0.03  # not blank


# ---------------------------------------------------------------- record access
@pytest.mark.parametrize("name", CASES)
def test_segments_split_record(cases, name):
    _, rec = cases[name]
    segs = _plot.segments(rec)
    per_stride = 3 if name.endswith("ricochet") else 2
    assert len(segs) == 2 * per_stride
    assert segs[0].start == 0 and segs[-1].stop == len(rec.times)
    for a, b in zip(segs, segs[1:]):
        assert a.stop == b.start
        assert b.t0 == pytest.approx(a.t1, abs=1e-12)
    assert [s.swapped for s in segs[:per_stride]] == [False] * (per_stride - 1) + [True]
    if per_stride == 3:
        assert segs[1].phase == FLIGHT


@pytest.mark.parametrize("name", CASES)
def test_pose_at_sample_times_is_the_record(cases, name):
    _, rec = cases[name]
    for seg in _plot.segments(rec):
        for i in range(seg.start, seg.stop):
            # at a phase boundary the earlier phase owns "left", the later "right"
            side = "right" if i == seg.start and seg.start > 0 else "left"
            pose = _plot.pose_at(rec, float(rec.times[i]), side=side)
            assert set(pose) == set(rec.points)
            for nm, xy in rec.points.items():
                np.testing.assert_array_equal(pose[nm], xy[i])


def test_pose_at_interpolates_within_a_phase(cases):
    _, rec = cases["three-link ricochet"]
    i = 5
    t = 0.5 * (rec.times[i] + rec.times[i + 1])
    pose = _plot.pose_at(rec, t)
    for nm, xy in rec.points.items():
        np.testing.assert_allclose(pose[nm], 0.5 * (xy[i] + xy[i + 1]), atol=1e-15)
    with pytest.raises(ValueError, match="outside"):
        _plot.pose_at(rec, rec.times[-1] + 1.0)


@pytest.mark.parametrize("name", CASES)
def test_snapshot_times(cases, name):
    _, rec = cases[name]
    snaps = _plot.snapshot_times(rec, n_swing=7, n_flight=5)
    kinds = [k for _, k, _ in snaps]
    times = np.array([t for t, _, _ in snaps])
    assert kinds[0] == "mid-swing" and kinds[-1] == "mid-swing"
    assert times[0] == 0.0 and times[-1] == pytest.approx(rec.stride_period)
    assert kinds.count("catch") == 1
    assert np.all(np.diff(times) >= 0)
    if name.endswith("ricochet"):
        assert kinds.count("release") == 1 and kinds.count("flight") == 3
        flight = [t for t, k, _ in snaps if k in ("flight", "release", "catch")]
        np.testing.assert_allclose(np.diff(sorted(flight)), (rec.t_catch - rec.t_release) / 4)
    else:
        assert "flight" not in kinds
    # the catch pose has the swing hand on its handhold
    catch = _plot.pose_at(rec, rec.t_catch)
    np.testing.assert_allclose(catch["swing hand"], [rec.holds[1], 0.0], atol=1e-8)


# ---------------------------------------------------------------- hand to hold
@pytest.mark.parametrize("name", CASES)
def test_hand_distance_meets_hold_flat(cases, name):
    model, rec = cases[name]
    t, dx, dy = _plot.hand_to_hold(model, rec)
    assert t[-1] == pytest.approx(rec.t_catch)
    assert np.all(np.diff(t) > 0)
    assert abs(dy[-1]) < 1e-6
    assert abs(dx[-1]) < 1e-6
    assert np.all(dy > -1e-9)  # the hand stays below the ceiling
    slope = np.diff(dy) / np.diff(t)
    mid = np.argmin(np.abs(t[:-1] - 0.5 * rec.t_catch))
    assert abs(slope[-1]) < 0.1 * abs(slope[mid]), (slope[-1], slope[mid])


def test_energy_parts_sum(cases):
    model, rec = cases["three-link ricochet"]
    T, V, E = _plot.energy_parts(model, rec)
    np.testing.assert_allclose(T + V, rec.energy, atol=1e-12)
    assert np.all(T > 0) and np.all(V < 0)


# ---------------------------------------------------------------- files
@pytest.mark.parametrize("name", CASES)
def test_plot_snapshots(cases, name, tmp_path):
    model, rec = cases[name]
    out = _plot.plot_snapshots(model, rec, tmp_path / "snap.png", title=name)
    assert out == str(tmp_path / "snap.png")
    _check_png(out)


@pytest.mark.parametrize("name", CASES)
def test_plot_hand_distance(cases, name, tmp_path):
    model, rec = cases[name]
    _check_png(_plot.plot_hand_distance(model, rec, tmp_path / "hand.png"))


def test_plot_summary(cases, tmp_path):
    items = [(name, *cases[name]) for name in CASES]
    _check_png(_plot.plot_summary(items, tmp_path / "summary.png"), min_w=600)


def test_massless_arm_model_draws(tmp_path):
    """A massless-arm model: no swing hand, the virtual hand goes to the hold."""
    model = jb.point_mass_model()
    s = solve(model, Gait("ricochet"), [5.0], release_deg=30, fix_rates=[0])
    rec = simulate_strides(
        model, Gait("ricochet"), s.params, s.half.t_release, s.half.t_section, 1, samples=17
    )
    t, dx, dy = _plot.hand_to_hold(model, rec)
    assert abs(dx[-1]) < 1e-6 and abs(dy[-1]) < 1e-6
    _check_png(_plot.plot_snapshots(model, rec, tmp_path / "pm.png"))


def test_animate_gif(cases, tmp_path):
    from PIL import Image

    model, rec = cases["three-link ricochet"]
    fps = 20
    out = _plot.animate(model, rec, tmp_path / "a.gif", fps=fps)
    n = len(_plot.frame_times(rec, fps))
    assert n == int(np.floor(2 * rec.stride_period * fps)) + 1
    with Image.open(out) as im:
        assert im.n_frames == n
        assert im.size[0] >= 300
    one = _plot.animate(model, rec, tmp_path / "b.gif", fps=fps, strides=1)
    with Image.open(one) as im:
        assert im.n_frames == len(_plot.frame_times(rec, fps, strides=1)) < n


def test_animate_bad_requests(cases, tmp_path):
    model, rec = cases["two-link continuous"]
    with pytest.raises(ValueError, match="unknown animation format"):
        _plot.animate(model, rec, tmp_path / "a.avi")
    with pytest.raises(ValueError, match="strides"):
        _plot.animate(model, rec, tmp_path / "a.gif", strides=5)


def test_animate_mp4(cases, tmp_path, monkeypatch):
    import builtins

    model, rec = cases["two-link continuous"]
    real_import = builtins.__import__

    def no_ffmpeg(name, *args, **kw):
        if name == "imageio_ffmpeg":
            raise ImportError(name)
        return real_import(name, *args, **kw)

    with monkeypatch.context() as m:
        m.setattr(builtins, "__import__", no_ffmpeg)
        with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
            _plot.animate(model, rec, tmp_path / "a.mp4")
    pytest.importorskip("imageio_ffmpeg")
    out = _plot.animate(model, rec, tmp_path / "a.mp4", fps=10, strides=1)
    with open(out, "rb") as f:
        head = f.read(64)
    assert b"ftyp" in head


def test_assert_picture_refuses_a_blank_image(tmp_path):
    """The check can fail: a blank figure of the right size is refused, a drawn one passes."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    blank = Figure(figsize=(4, 4), dpi=100)
    blank.savefig(tmp_path / "blank.png")
    drawn = Figure(figsize=(4, 4), dpi=100)
    drawn.add_subplot().plot(np.sin(np.linspace(0, 6, 50)))
    drawn.savefig(tmp_path / "drawn.png")
    assert_picture(tmp_path / "drawn.png")
    try:
        assert_picture(tmp_path / "blank.png")
    except AssertionError as e:
        assert "colours" in str(e) or "background" in str(e)
    else:
        raise AssertionError("a blank image passed")
