"""Pictures of simulated strides: stick-figure snapshots, hand distance and energy,
animations and a one-page summary.

Everything draws on `matplotlib.figure.Figure` objects with the Agg canvas, so nothing
here touches pyplot's global state or a user's interactive backend.

All poses are taken from a `StrideRecord` (`jaxbrach.simulate_strides`): a pose at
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

from ..stride.reconstruct import FLIGHT, StrideRecord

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

    Attributes:
        start: the phase's first sample.
        stop: one past its last sample.
        stride: the stride it belongs to.
        phase: 0 pinned, 1 flight.
        swapped: True for the pinned phase after the catch (hands relabelled).
        t0: its first sample's time (s).
        t1: its last sample's time (s).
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

    Arguments:
        rec: a `StrideRecord` (`simulate_strides`).

    Returns:
        The `Segment`s, one per phase.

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


def phase_at(rec: StrideRecord, t: float, side: str = "left") -> Segment:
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


def interpolate_pose(rec: StrideRecord, seg: Segment, t: float) -> dict[str, np.ndarray]:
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

    Arguments:
        rec: a `StrideRecord`.
        t: the world time (s).
        side: "left" (the earlier phase at a boundary) or "right" (the later one).

    Returns:
        name -> (x, y) positions (m) of the record's points ("shoulder", "hips", ...).

    Raises:
        ValueError: if t lies outside the record.
    """
    return interpolate_pose(rec, phase_at(rec, t, side), t)


def next_hold(rec: StrideRecord, seg: Segment) -> float:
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


def _draw_arms_and_torso(
    ax, model, pts: dict, xy, arm_lw: float, lw: float, support_arm, label, kw
):
    """The arm polyline and the torso; returns the label still to be used (or None)."""
    if model.has_swing_arm or support_arm:
        # massless arms are thin: let the legend show the body instead
        ax.plot(xy[:, 0], xy[:, 1], lw=arm_lw, label=label if model.has_swing_arm else None, **kw)
        if model.has_swing_arm:
            label = None
    if model.has_torso and "hips" in pts:
        sh, hp = pts["shoulder"], pts["hips"]
        ax.plot([sh[0], hp[0]], [sh[1], hp[1]], lw=2.2 * lw, label=label, **kw)
        label = None
    return label


def _draw_virtual_arm(ax, model, pts: dict, virtual_hold: float, arm_lw: float, kw):
    """A dashed massless arm of the arm's reach from the shoulder towards `virtual_hold`."""
    sh = np.asarray(pts["shoulder"])
    d = np.array([virtual_hold, 0.0]) - sh
    dist = float(np.hypot(*d))
    if dist > 0:
        hand = sh + min(float(model.arm_reach), dist) * d / dist
        ax.plot([sh[0], hand[0]], [sh[1], hand[1]], lw=arm_lw, ls="--", **kw)


def _draw_joints(ax, model, pts: dict, chain: list, color, alpha: float, lw: float, zorder):
    """The joints along the arm chain as open dots (models with a swing arm only)."""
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


def _draw_coms(ax, model, pts: dict, color, alpha: float, lw: float, zorder, label):
    """Link centres of mass as small dots, the whole-body COM as a ringed dot."""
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
            ax.plot(*pts["com"], "o", ms=0.8 * lw, color=color, alpha=alpha, zorder=zorder + 0.4)


def draw_pose(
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
    label = _draw_arms_and_torso(ax, model, pts, xy, arm_lw, lw, support_arm, label, kw)
    if not model.has_swing_arm and virtual_hold is not None:
        _draw_virtual_arm(ax, model, pts, virtual_hold, arm_lw, kw)
    _draw_joints(ax, model, pts, chain, color, alpha, lw, zorder)
    if coms:
        _draw_coms(ax, model, pts, color, alpha, lw, zorder, label)


def draw_ceiling(ax, x0: float, x1: float, holds: Sequence[float], height: float):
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


def new_figure(w: float, h: float, dpi: float = 110) -> Figure:
    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, out_path):
    """Write fig to out_path and return the path; with out_path None, return fig itself
    (`jaxbrach.plot`)."""
    if out_path is None:
        return fig
    out_path = os.fspath(out_path)
    d = os.path.dirname(out_path)
    if d:
        os.makedirs(d, exist_ok=True)
    fig.savefig(out_path, bbox_inches="tight", pad_inches=0.15)
    return out_path
