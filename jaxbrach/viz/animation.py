"""Animations of several strides (GIF, or MP4 with imageio-ffmpeg)."""

from __future__ import annotations

import os

import numpy as np

from ..stride.reconstruct import FLIGHT, StrideRecord
from .poses import (
    draw_ceiling,
    draw_pose,
    interpolate_pose,
    new_figure,
    next_hold,
    phase_at,
    segments,
)


# --------------------------------------------------------------------------- animation
def frame_times(rec: StrideRecord, fps: float = 30, strides: int | None = None) -> np.ndarray:
    """Uniform frame times (real time at `fps`) over the first `strides` strides.

    Arguments:
        rec: a `StrideRecord`.
        fps: frames per second of real time.
        strides: how many of the record's strides (default all).

    Returns:
        (F,) world times (s).

    Raises:
        ValueError: `strides` outside 1..(the record's strides) or `fps` <= 0.
    """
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


def _frame_figure(height: float, width: float):
    """The animation's figure: axes of that aspect (m) and a time readout strip below."""
    # Even pixel sizes (libx264 with yuv420p needs them).
    w_px = 640
    strip = 28  # pixels below the axes for the time readout
    h_ax = max(w_px * height / width, 200)
    h_px = 2 * int(round((h_ax + strip) / 2))
    fig = new_figure(w_px / 100, h_px / 100, dpi=100)
    ax = fig.add_axes((0.0, strip / h_px, 1.0, 1.0 - strip / h_px))
    readout = fig.text(0.02, 0.5 * strip / h_px, "", va="center", fontsize=9, family="monospace")
    return fig, ax, readout


def animate(
    model, rec: StrideRecord, out_path, *, fps: float = 30, strides: int | None = None
) -> str:
    """Animate the record's strides along the ceiling (camera following the shoulder,
    with a time readout) to a .gif (Pillow) or .mp4 (ffmpeg from imageio-ffmpeg).

    The record is resampled to uniform frame times (`frame_times`).

    Arguments:
        model: the model the record was simulated with.
        rec: a `StrideRecord` (`simulate_strides`).
        out_path: the file to write: ".gif" or ".mp4".
        fps: frames per second (real time).
        strides: how many of the record's strides (default all).

    Returns:
        The file written.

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

    fig, ax, readout = _frame_figure(height + ceil_h, 2 * half_w)
    x_all0 = float(allxy[:, 0].min()) - 2 * half_w
    x_all1 = float(allxy[:, 0].max()) + 2 * half_w
    with matplotlib.rc_context(rc), writer.saving(fig, out_path, dpi=100):
        for t in times:
            seg = phase_at(rec, float(t), "left")
            pts = interpolate_pose(rec, seg, float(t))
            ax.cla()
            draw_ceiling(ax, x_all0, x_all1, rec.holds, ceil_h)
            done = [s for s in segs if s.t1 <= t] + [seg]
            trail = np.concatenate(
                [com_trail[s.start : s.stop][rec.times[s.start : s.stop] <= t] for s in done]
            )
            if len(trail):
                ax.plot(trail[:, 0], trail[:, 1], color="0.75", lw=1, zorder=2)
            virtual = next_hold(rec, seg) if seg.phase == FLIGHT else None
            draw_pose(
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
