"""Pictures of simulated strides: stick-figure snapshots, hand distance and energy,
animations and a one-page summary.

Everything draws on `matplotlib.figure.Figure` objects with the Agg canvas, so nothing
here touches pyplot's global state or a user's interactive backend.

All poses are taken from a `StrideRecord` (`jaxbrach._stride.simulate_strides`): a pose at
time t is the record's samples interpolated linearly *within the phase* that contains t
(`pose_at`), so a pose at a sample time is exactly the simulated state there.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ._stride import FLIGHT, StrideRecord

__all__ = [
    "Segment",
    "animate",
    "energy_parts",
    "frame_times",
    "hand_distance",
    "plot_hand_distance",
    "plot_snapshots",
    "plot_summary",
    "pose_at",
    "segments",
    "snapshot_times",
]

# Colours of the highlighted poses and of the ordinary snapshots.
C_MID = "tab:blue"
C_RELEASE = "tab:red"
C_CATCH = "tab:green"
C_SWING = "0.55"
C_FLIGHT = "tab:purple"
C_CEILING = "0.3"


# --------------------------------------------------------------------------- record access
@dataclasses.dataclass(frozen=True)
class Segment:
    """One phase of a record: samples `start:stop`, times t0..t1 (world time).

    `swapped` is True for the pinned phase after the catch (hands relabelled).
    """

    start: int
    stop: int
    stride: int
    phase: int
    swapped: bool
    t0: float
    t1: float


def segments(rec: StrideRecord) -> list[Segment]:
    """The phases of a record, in time order.

    Each stride has the phases [pinned, flight, pinned after the swap] (ricochet) or
    [pinned, pinned after the swap] (continuous contact), each with the same number of
    samples.

    Raises:
        ValueError: if the record does not split into equal phases.
    """
    n = len(rec.times)
    n_strides = int(np.max(rec.stride)) + 1
    per_stride = 3 if np.any(rec.phase == FLIGHT) else 2
    n_seg = n_strides * per_stride
    if n % n_seg:
        raise ValueError(
            f"record of {n} samples does not split into {n_seg} equal phases "
            f"({n_strides} strides x {per_stride} phases)"
        )
    m = n // n_seg
    out = []
    for i in range(n_seg):
        a, b = i * m, (i + 1) * m
        out.append(
            Segment(
                start=a,
                stop=b,
                stride=int(rec.stride[a]),
                phase=int(rec.phase[a]),
                swapped=(i % per_stride) == per_stride - 1,
                t0=float(rec.times[a]),
                t1=float(rec.times[b - 1]),
            )
        )
    return out


def _locate(rec: StrideRecord, t: float, side: str = "left") -> Segment:
    """The phase containing time t; at a phase boundary the earlier one (`side="left"`)
    or the later one (`side="right"`)."""
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    segs = segments(rec)
    tol = 1e-9 * max(rec.stride_period, 1e-12)
    hits = [s for s in segs if s.t0 - tol <= t <= s.t1 + tol]
    if not hits:
        raise ValueError(f"time {t} is outside the record ({rec.times[0]} .. {rec.times[-1]} s)")
    return hits[0] if side == "left" else hits[-1]


def _interp(rec: StrideRecord, seg: Segment, t: float) -> dict[str, np.ndarray]:
    ts = rec.times[seg.start : seg.stop]
    t = float(np.clip(t, ts[0], ts[-1]))
    out = {}
    for name, xy in rec.points.items():
        xy = np.asarray(xy)[seg.start : seg.stop]
        out[name] = np.array([np.interp(t, ts, xy[:, 0]), np.interp(t, ts, xy[:, 1])])
    return out


def pose_at(rec: StrideRecord, t: float, *, side: str = "left") -> dict[str, np.ndarray]:
    """Positions (name -> (2,) array) of the record's points at world time t.

    Interpolates linearly between the samples of the phase containing t, so at a sample
    time the pose is exactly the recorded one. At a phase boundary (release, catch, stride
    end) the earlier phase is used unless `side="right"`; at the catch the two differ in
    labels only (the swing hand becomes the support hand).

    Raises:
        ValueError: if t lies outside the record.
    """
    return _interp(rec, _locate(rec, t, side), t)


def _next_hold(rec: StrideRecord, seg: Segment) -> float:
    """x of the handhold the swing hand is heading for during `seg`."""
    k = seg.stride + (2 if seg.swapped else 1)
    if k < len(rec.holds):
        return float(rec.holds[k])
    return float(rec.holds[-1] + (k - len(rec.holds) + 1) * rec.stride_length)


# --------------------------------------------------------------------------- pose drawing
def _arm_chain(model) -> list[str]:
    """Point names along the arms: support hand -> ... -> shoulder -> ... -> swing hand."""
    support = ["support hand"] + ["support " + j for j in model.joint_names[::-1][1:]]
    swing = ["swing " + j for j in model.joint_names] if model.has_swing_arm else []
    return support + ["shoulder"] + swing


def _draw_pose(
    ax,
    model,
    pts: dict,
    *,
    color="k",
    alpha: float = 1.0,
    lw: float = 3.0,
    virtual_hold: float | None = None,
    support_arm: bool = True,
    coms: bool = True,
    zorder: float = 3,
    label: str | None = None,
):
    """Draw one pose (a point dict at one time) onto `ax`.

    Arms are drawn as one polyline support hand -> shoulder -> swing hand (the same
    physical chain before and after a hand swap), the torso thicker, link centres of mass
    as small dots and the whole-body COM as a ringed dot. Massless arms are thin lines; with
    `virtual_hold` a massless model also gets a dashed virtual arm of the arm's reach from
    the shoulder towards that handhold (flight and catch), and `support_arm=False` leaves
    out its released massless arm (in flight it carries no state worth drawing: its frozen
    angle is a convention of the model).
    """
    kw = dict(color=color, alpha=alpha, solid_capstyle="round", zorder=zorder)
    chain = [nm for nm in _arm_chain(model) if nm in pts]
    xy = np.array([pts[nm] for nm in chain])
    arm_lw = lw if model.has_swing_arm else max(lw / 3, 0.8)
    if model.has_swing_arm or support_arm:
        # massless arms are thin: let the legend show the body instead
        ax.plot(xy[:, 0], xy[:, 1], lw=arm_lw, label=label if model.has_swing_arm else None, **kw)
        if model.has_swing_arm:
            label = None
    if model.has_torso and "hips" in pts:
        sh, hp = pts["shoulder"], pts["hips"]
        ax.plot([sh[0], hp[0]], [sh[1], hp[1]], lw=2.2 * lw, label=label, **kw)
        label = None
    if not model.has_swing_arm and virtual_hold is not None:
        sh = np.asarray(pts["shoulder"])
        d = np.array([virtual_hold, 0.0]) - sh
        dist = float(np.hypot(*d))
        if dist > 0:
            hand = sh + min(float(model.arm_reach), dist) * d / dist
            ax.plot([sh[0], hand[0]], [sh[1], hand[1]], lw=arm_lw, ls="--", **kw)
    joints = chain[1:-1] if model.has_swing_arm else []
    if joints:
        j = np.array([pts[nm] for nm in joints])
        ax.plot(
            j[:, 0],
            j[:, 1],
            "o",
            ms=0.9 * lw,
            mfc="white",
            mec=color,
            mew=0.8,
            alpha=alpha,
            zorder=zorder + 0.1,
        )
    if coms:
        masses = np.asarray(model.masses)
        link_coms = [
            pts[f"com {nm}"]
            for nm, mass in zip(model.link_names, masses)
            if mass > 0 and f"com {nm}" in pts
        ]
        if link_coms:
            c = np.array(link_coms)
            ax.plot(
                c[:, 0],
                c[:, 1],
                "o",
                ms=0.9 * lw,
                color=color,
                mec="white",
                mew=0.5,
                alpha=alpha,
                zorder=zorder + 0.2,
            )
        if "com" in pts:
            if not model.has_torso and not model.has_swing_arm:  # the point mass itself
                ax.plot(
                    *pts["com"],
                    "o",
                    ms=4.0 * lw,
                    mfc=color,
                    mec="k",
                    mew=0.8,
                    alpha=alpha,
                    zorder=zorder + 0.3,
                    label=label,
                )
            else:  # whole-body COM: a ring around a dot
                ax.plot(
                    *pts["com"],
                    "o",
                    ms=2.2 * lw,
                    mfc="white",
                    mec=color,
                    mew=1.2,
                    alpha=alpha,
                    zorder=zorder + 0.3,
                    label=label,
                )
                ax.plot(
                    *pts["com"], "o", ms=0.8 * lw, color=color, alpha=alpha, zorder=zorder + 0.4
                )


def _draw_ceiling(ax, x0: float, x1: float, holds: Sequence[float], height: float):
    """The ceiling y = 0 as a line with hatching above it, handholds as triangles."""
    ax.fill_between(
        [x0, x1],
        0.0,
        height,
        facecolor="none",
        edgecolor=C_CEILING,
        hatch="////",
        linewidth=0.0,
        zorder=1,
    )
    ax.plot([x0, x1], [0.0, 0.0], color=C_CEILING, lw=1.5, zorder=2)
    h = np.asarray(holds, float)
    ax.plot(h, np.zeros_like(h), "v", color="k", ms=7, zorder=6, clip_on=True)


def _new_figure(w: float, h: float, dpi: float = 110) -> Figure:
    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, out_path) -> str:
    out_path = os.fspath(out_path)
    d = os.path.dirname(out_path)
    if d:
        os.makedirs(d, exist_ok=True)
    fig.savefig(out_path, bbox_inches="tight", pad_inches=0.15)
    return out_path


# --------------------------------------------------------------------------- snapshots
def snapshot_times(rec: StrideRecord, n_swing: int = 7, n_flight: int = 5) -> list[tuple]:
    """Snapshot times of stride 0: a list of (t, kind, side) with kind one of
    "mid-swing", "release", "catch", "swing", "flight" and `side` for `pose_at`.

    Swing snapshots are equally spaced over the total pinned time of the stride (the
    swing before the release and the swing after the catch, placed end to end, so they
    mirror about the hand swap); flight snapshots are equally spaced over the flight. For
    continuous contact release and catch coincide.
    """
    if n_swing < 2 or n_flight < 2:
        raise ValueError("need n_swing >= 2 and n_flight >= 2 (the end poses are included)")
    T = rec.stride_period
    t_c = rec.t_catch
    t_r = rec.t_release if np.any(rec.phase == FLIGHT) else t_c
    swing_total = t_r + (T - t_c)
    out: list[tuple] = [(0.0, "mid-swing", "left")]
    for s in np.linspace(0.0, swing_total, n_swing)[1:-1]:
        if np.isclose(s, t_r, rtol=0, atol=1e-12 * T):
            continue
        if s < t_r:
            out.append((float(s), "swing", "left"))
        else:
            out.append((float(t_c + (s - t_r)), "swing", "right"))
    if t_c > t_r:
        for t in np.linspace(t_r, t_c, n_flight)[1:-1]:
            out.append((float(t), "flight", "left"))
        out.append((t_r, "release", "left"))
        out.append((t_c, "catch", "left"))
    else:
        out.append((t_c, "catch", "left"))
    out.append((T, "mid-swing", "left"))
    return sorted(out, key=lambda x: x[0])


def _draw_snapshots(
    ax,
    model,
    rec: StrideRecord,
    *,
    n_swing=7,
    n_flight=5,
    lw=3.0,
    legend: bool = True,
    margin: float = 0.12,
):
    """Draw the snapshot figure of stride 0 onto `ax` (reused by the summary page)."""
    snaps = snapshot_times(rec, n_swing, n_flight)
    ricochet = rec.t_catch > rec.t_release and np.any(rec.phase == FLIGHT)
    style = {
        "swing": dict(color=C_SWING, alpha=0.55, zorder=3),
        "flight": dict(color=C_FLIGHT, alpha=0.45, zorder=3),
        "mid-swing": dict(color=C_MID, alpha=1.0, zorder=4),
        "release": dict(color=C_RELEASE, alpha=1.0, zorder=5),
        "catch": dict(color=C_CATCH, alpha=1.0, zorder=5),
    }
    t_r = rec.t_release if ricochet else rec.t_catch
    dt_swing = (t_r + rec.stride_period - rec.t_catch) / (n_swing - 1)
    all_xy = []
    labelled = set()
    for t, kind, side in snaps:
        seg = _locate(rec, t, side)
        pts = _interp(rec, seg, t)
        virtual = None
        if not model.has_swing_arm and (seg.phase == FLIGHT or kind == "catch"):
            virtual = _next_hold(rec, seg)
        if kind == "release":
            lab = f"release  t = {t:.3f} s"
        elif kind == "catch":
            lab = f"catch  t = {t:.3f} s" if ricochet else f"catch / release  t = {t:.3f} s"
        elif kind == "mid-swing":
            lab = "mid-swing  t = 0, T"
        elif kind == "flight":
            lab = f"flight  (every {(rec.t_catch - rec.t_release) / (n_flight - 1):.3f} s)"
        else:
            lab = f"swing  (every {dt_swing:.3f} s)"
        lab = None if kind in labelled else lab
        labelled.add(kind)
        _draw_pose(
            ax,
            model,
            pts,
            lw=lw,
            virtual_hold=virtual,
            label=lab,
            support_arm=seg.phase != FLIGHT,
            **style[kind],
        )
        hidden = not model.has_swing_arm and seg.phase == FLIGHT  # the released arm
        drawn = [v for k, v in pts.items() if not (hidden and "support" in k)]
        all_xy.append(np.array(drawn))
    all_xy = np.concatenate(all_xy)
    holds = [h for h in rec.holds[:2]]
    x0 = min(all_xy[:, 0].min(), min(holds)) - margin
    x1 = max(all_xy[:, 0].max(), max(holds)) + margin
    y0 = all_xy[:, 1].min() - margin
    ceil_h = 0.06 * max(x1 - x0, -y0)
    _draw_ceiling(ax, x0, x1, holds, ceil_h)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, ceil_h)
    ax.set_aspect("equal")
    if legend:
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=8, frameon=False
        )
    return x0, x1, y0, ceil_h


def plot_snapshots(
    model,
    rec: StrideRecord,
    out_path,
    *,
    n_swing: int = 7,
    n_flight: int = 5,
    title: str | None = None,
) -> str:
    """Stick-figure snapshots of stride 0 below the ceiling; returns the file written.

    Swing snapshots (grey) are equally spaced in time over the pinned swing, flight
    snapshots (purple) separately over the flight; the symmetric mid-swing poses (t = 0 and
    t = T, blue), the release (red) and the catch (green) are highlighted. Links are drawn
    at their real lengths (torso thicker), centres of mass as dots, handholds as triangles.
    """
    # A first pass on a scratch axes gives the extent, hence the figure's aspect.
    scratch = _new_figure(6, 4)
    x0, x1, y0, y1 = _draw_snapshots(
        scratch.add_subplot(), model, rec, n_swing=n_swing, n_flight=n_flight, legend=False
    )
    w = 9.0
    h = min(max(w * (y1 - y0) / (x1 - x0) + 1.6, 3.0), 12.0)
    fig = _new_figure(w, h)
    ax = fig.add_subplot()
    _draw_snapshots(ax, model, rec, n_swing=n_swing, n_flight=n_flight)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        title = (
            f"{model.name}: stride period {rec.stride_period:.3f} s, "
            f"stride length {rec.stride_length:.3f} m"
        )
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, out_path)


# --------------------------------------------------------------------------- hand distance
def _before_catch(rec: StrideRecord, stride: int = 0) -> np.ndarray:
    """Sample indices of a stride from its start to the catch (boundary duplicates dropped)."""
    idx = []
    for s in segments(rec):
        if s.stride == stride and not s.swapped:
            r = np.arange(s.start, s.stop)
            if idx and np.isclose(rec.times[r[0]], rec.times[idx[-1][-1]]):
                r = r[1:]
            idx.append(r)
    return np.concatenate(idx)


def hand_distance(model, rec: StrideRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance of the swing hand from its next handhold over stride 0, up to the catch.

    Returns (t, dx, dy) with dx = x_hold - x_hand and dy = 0 - y_hand (the hold is on the
    ceiling), both 0 at the catch. For massless-arm models the hand is the virtual hand:
    the point at the arm's reach from the shoulder towards the next hold, so that
    hypot(dx, dy) = |hold - shoulder| - reach.
    """
    idx = _before_catch(rec, 0)
    t = rec.times[idx]
    hold = np.array([float(rec.holds[1]), 0.0])
    if model.has_swing_arm:
        hand = np.asarray(rec.points["swing hand"])[idx]
    else:
        sh = np.asarray(rec.points["shoulder"])[idx]
        d = hold[None, :] - sh
        dist = np.hypot(d[:, 0], d[:, 1])
        hand = sh + float(model.arm_reach) * d / dist[:, None]
    return t, hold[0] - hand[:, 0], hold[1] - hand[:, 1]


def energy_parts(model, rec: StrideRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinetic, potential (V = 0 at the ceiling) and total energy of every sample."""
    V = float(model.total_mass) * float(model.g) * np.asarray(rec.points["com"])[:, 1]
    E = np.asarray(rec.energy)
    return E - V, V, E


def plot_hand_distance(model, rec: StrideRecord, out_path) -> str:
    """(a) horizontal and vertical distance of the swing hand from its next handhold vs
    time up to the catch (which it reaches with zero slope); (b) kinetic, potential and
    total energy over stride 0. Returns the file written."""
    t, dx, dy = hand_distance(model, rec)
    ricochet = bool(np.any(rec.phase == FLIGHT))
    fig = _new_figure(7.5, 6.5)
    ax1, ax2 = fig.subplots(2, 1)
    ax1.axhline(0.0, color="0.7", lw=0.8)
    ax1.plot(t, dx, lw=2, label=r"horizontal $x_\mathrm{hold} - x_\mathrm{hand}$")
    ax1.plot(t, dy, lw=2, label=r"vertical $y_\mathrm{hold} - y_\mathrm{hand}$")
    ax1.axvline(rec.t_catch, color=C_CATCH, ls="--", lw=1.2)
    ax1.annotate(
        "catch",
        (rec.t_catch, ax1.get_ylim()[1]),
        xytext=(-4, -12),
        textcoords="offset points",
        ha="right",
        color=C_CATCH,
    )
    if ricochet:
        ax1.axvline(rec.t_release, color=C_RELEASE, ls="--", lw=1.2)
        ax1.annotate(
            "release",
            (rec.t_release, ax1.get_ylim()[1]),
            xytext=(4, -12),
            textcoords="offset points",
            ha="left",
            color=C_RELEASE,
        )
    what = "swing hand" if model.has_swing_arm else "virtual swing hand (arm reach)"
    ax1.set_title(f"(a) {model.name}: {what} to its next handhold", fontsize=10)
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("distance (m)")
    ax1.legend(fontsize=8, loc="lower left")

    idx = np.concatenate([np.arange(s.start, s.stop) for s in segments(rec) if s.stride == 0])
    T, V, E = energy_parts(model, rec)
    ts = rec.times[idx]
    ax2.plot(ts, T[idx], lw=2, label="kinetic T")
    ax2.plot(ts, V[idx], lw=2, label="potential V (0 at the ceiling)")
    ax2.plot(ts, E[idx], lw=2, color="k", label="total E = T + V")
    ax2.axvline(rec.t_catch, color=C_CATCH, ls="--", lw=1.2)
    if ricochet:
        ax2.axvline(rec.t_release, color=C_RELEASE, ls="--", lw=1.2)
    ax2.set_title(
        f"(b) energy over one stride (relative drift {rec.energy_drift:.1e})", fontsize=10
    )
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("energy (J)")
    ax2.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, out_path)


# --------------------------------------------------------------------------- animation
def frame_times(rec: StrideRecord, fps: float = 30, strides: int | None = None) -> np.ndarray:
    """Uniform frame times (real time at `fps`) over the first `strides` strides."""
    n_rec = int(np.max(rec.stride)) + 1
    k = n_rec if strides is None else int(strides)
    if not 1 <= k <= n_rec:
        raise ValueError(f"strides must be in 1..{n_rec} (the record has {n_rec}), got {k}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    t_end = k * rec.stride_period
    n = int(np.floor(t_end * fps + 1e-9)) + 1
    return np.arange(n) / fps


def _writer(out_path: str, fps: float):
    from matplotlib import animation

    ext = os.path.splitext(out_path)[1].lower()
    if ext == ".gif":
        return animation.PillowWriter(fps=fps), {}
    if ext == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError:
            raise RuntimeError(
                "MP4 needs the imageio-ffmpeg package: pip install imageio-ffmpeg "
                "(or ask for a .gif)"
            ) from None
        rc = {"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}
        return animation.FFMpegWriter(
            fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]
        ), rc
    raise ValueError(f"unknown animation format {ext or '(none)'!r}: use .gif or .mp4")


def animate(
    model, rec: StrideRecord, out_path, *, fps: float = 30, strides: int | None = None
) -> str:
    """Animate the record's strides along the ceiling (camera following the shoulder,
    with a time readout) to a .gif (Pillow) or .mp4 (ffmpeg from imageio-ffmpeg).

    The record is resampled to uniform frame times (`frame_times`). Returns the file
    written.

    Raises:
        ValueError: an unknown file extension or a bad `strides`/`fps`.
        RuntimeError: MP4 asked for without the imageio-ffmpeg package.
    """
    import matplotlib

    out_path = os.fspath(out_path)
    times = frame_times(rec, fps, strides)
    writer, rc = _writer(out_path, fps)
    d = os.path.dirname(out_path)
    if d:
        os.makedirs(d, exist_ok=True)

    sh = np.asarray(rec.points["shoulder"])
    allxy = np.concatenate([np.asarray(v) for v in rec.points.values()])
    y_low = float(allxy[:, 1].min()) - 0.1
    reach = float(model.arm_reach)
    half_w = max(0.5 * rec.stride_length + reach, -y_low) * 1.1
    height = -y_low + 0.12
    ceil_h = 0.08
    com_trail = np.asarray(rec.points["com"])
    segs = segments(rec)

    # Even pixel sizes (libx264 with yuv420p needs them).
    w_px = 640
    strip = 28  # pixels below the axes for the time readout
    h_ax = max(w_px * (height + ceil_h) / (2 * half_w), 200)
    h_px = 2 * int(round((h_ax + strip) / 2))
    fig = _new_figure(w_px / 100, h_px / 100, dpi=100)
    ax = fig.add_axes((0.0, strip / h_px, 1.0, 1.0 - strip / h_px))
    readout = fig.text(0.02, 0.5 * strip / h_px, "", va="center", fontsize=9, family="monospace")
    x_all0 = float(allxy[:, 0].min()) - 2 * half_w
    x_all1 = float(allxy[:, 0].max()) + 2 * half_w
    with matplotlib.rc_context(rc), writer.saving(fig, out_path, dpi=100):
        for t in times:
            seg = _locate(rec, float(t), "left")
            pts = _interp(rec, seg, float(t))
            ax.cla()
            _draw_ceiling(ax, x_all0, x_all1, rec.holds, ceil_h)
            done = [s for s in segs if s.t1 <= t] + [seg]
            trail = np.concatenate(
                [com_trail[s.start : s.stop][rec.times[s.start : s.stop] <= t] for s in done]
            )
            if len(trail):
                ax.plot(trail[:, 0], trail[:, 1], color="0.75", lw=1, zorder=2)
            virtual = _next_hold(rec, seg) if seg.phase == FLIGHT else None
            _draw_pose(
                ax,
                model,
                pts,
                color="k",
                lw=3.5,
                virtual_hold=virtual,
                support_arm=seg.phase != FLIGHT,
            )
            cx = float(np.interp(t, rec.times[seg.start : seg.stop], sh[seg.start : seg.stop, 0]))
            ax.set_xlim(cx - half_w, cx + half_w)
            ax.set_ylim(y_low, ceil_h)
            ax.set_aspect("equal")
            ax.set_axis_off()
            phase = "flight" if seg.phase == FLIGHT else "swing"
            readout.set_text(f"{model.name}   t = {t:5.3f} s   stride {seg.stride + 1}   {phase}")
            writer.grab_frame()
    return out_path


# --------------------------------------------------------------------------- summary page
def plot_summary(
    items: Sequence[tuple],
    out_path,
    *,
    ncols: int | None = None,
    n_swing: int = 7,
    n_flight: int = 5,
) -> str:
    """A one-page PNG grid of snapshot panels; `items` is a list of (title, model, rec).
    Returns the file written."""
    items = list(items)
    if not items:
        raise ValueError("plot_summary needs at least one (title, model, rec) item")
    n = len(items)
    if ncols is None:
        ncols = min(n, 2 if n <= 4 else 3)
    nrows = int(np.ceil(n / ncols))
    fig = _new_figure(5.0 * ncols, 3.6 * nrows + 0.6)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, (title, model, rec) in zip(axes, items):
        _draw_snapshots(
            ax, model, rec, n_swing=n_swing, n_flight=n_flight, lw=2.0, legend=False, margin=0.08
        )
        ax.set_title(
            f"{title}\nT = {rec.stride_period:.3f} s, L = {rec.stride_length:.3f} m", fontsize=9
        )
        ax.tick_params(labelsize=7)
    for ax in axes[n:]:
        ax.set_axis_off()
    handles = [
        _legend_line(C_MID, "mid-swing (t = 0, T)"),
        _legend_line(C_RELEASE, "release"),
        _legend_line(C_CATCH, "catch"),
        _legend_line(C_SWING, "swing (equal time steps)"),
        _legend_line(C_FLIGHT, "flight (equal time steps)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return _save(fig, out_path)


def _legend_line(color, label):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, lw=3, label=label)


def plot_search_map(energy, phase, labels, codes, out_path, *, solutions=None, title=None) -> str:
    """The energy x phase plane of a batched search, each guess coloured by the distinct
    gait it converged to; failures in grey shades by result code.

    Arguments:
        energy, phase: (N,) mid-swing kinetic energy (J) and phase atan2(rate1, rate2) (rad).
        labels: (N,) distinct-solution index per guess, -1 where none.
        codes: (N,) per-guess result codes (`jaxbrach._search.CODES`).
        solutions: optional list of solution dicts (for the legend: energy, stride length).
    """
    from ._search import CODES

    energy, phase = np.asarray(energy), np.asarray(phase)
    labels, codes = np.asarray(labels), np.asarray(codes)
    fig = _new_figure(8.0, 5.2)
    ax = fig.subplots()
    greys = {1: "0.55", 2: "0.75", 3: "0.35", 4: "0.88", 5: "k"}
    for c, grey in greys.items():
        sel = (labels < 0) & (codes == c)
        if np.any(sel):
            ax.scatter(
                energy[sel],
                np.degrees(phase[sel]),
                s=10,
                c=grey,
                marker="s",
                label=f"{CODES[c]} ({int(np.sum(sel))})",
                edgecolors="none",
            )
    sel = (labels < 0) & (codes == 0)
    if np.any(sel):
        ax.scatter(
            energy[sel],
            np.degrees(phase[sel]),
            s=10,
            c="none",
            edgecolors="0.4",
            marker="s",
            label=f"converged, not confirmed ({int(np.sum(sel))})",
        )
    cmap = _colormap(max(int(labels.max()) + 1, 1))
    for k in range(int(labels.max()) + 1 if labels.size else 0):
        sel = labels == k
        lab = f"gait {k + 1} ({int(np.sum(sel))})"
        if solutions is not None and k < len(solutions):
            s = solutions[k]
            lab += f": L = {s['stride_length']:.3f} m, E = {s['energy']:.2f} J"
        ax.scatter(
            energy[sel],
            np.degrees(phase[sel]),
            s=12,
            color=cmap(k),
            marker="s",
            label=lab,
            edgecolors="none",
        )
    ax.set_xlabel("kinetic energy at mid-swing (J)")
    ax.set_ylabel("phase φ = atan2(θ̇1, θ̇2) (deg)")
    ax.set_title(title or "search map: which gait each guess converged to")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return _save(fig, out_path)


def _colormap(n: int):
    from matplotlib import colormaps

    return colormaps["tab10" if n <= 10 else "tab20"]
