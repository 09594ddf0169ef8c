"""Figures: stride snapshots, hand distance and energies, the search summary and map."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..stride.reconstruct import FLIGHT, StrideRecord
from .poses import (
    C_CATCH,
    C_FLIGHT,
    C_MID,
    C_RELEASE,
    C_SWING,
    draw_ceiling,
    draw_pose,
    interpolate_pose,
    new_figure,
    next_hold,
    phase_at,
    save_figure,
    segments,
)


# --------------------------------------------------------------------------- snapshots
def snapshot_times(rec: StrideRecord, n_swing: int = 7, n_flight: int = 5) -> list[tuple]:
    """Snapshot times of stride 0: a list of (t, kind, side) with kind one of
    "mid-swing", "release", "catch", "swing", "flight" and `side` for `pose_at`.

    Swing snapshots are equally spaced over the total pinned time of the stride (the
    swing before the release and the swing after the catch, placed end to end, so they
    mirror about the hand swap); flight snapshots are equally spaced over the flight. For
    continuous contact release and catch coincide.

    Arguments:
        rec: the simulated stride(s) (`simulate_strides`).
        n_swing: swing snapshots (>= 2, the end poses included).
        n_flight: flight snapshots (>= 2).

    Returns:
        A list of (t, kind, side).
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


def draw_snapshots(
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
        seg = phase_at(rec, t, side)
        pts = interpolate_pose(rec, seg, t)
        virtual = None
        if not model.has_swing_arm and (seg.phase == FLIGHT or kind == "catch"):
            virtual = next_hold(rec, seg)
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
        draw_pose(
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
    draw_ceiling(ax, x0, x1, holds, ceil_h)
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

    Arguments:
        model: the chain.
        rec: its simulated stride(s) (`simulate_strides`).
        out_path: the PNG file to write; None: return the figure (`jaxbrach.plot`).
        n_swing: swing snapshots.
        n_flight: flight snapshots.
        title: the title (default: model, stride period and length).

    Returns:
        The file written (or the matplotlib Figure).
    """
    # A first pass on a scratch axes gives the extent, hence the figure's aspect.
    scratch = new_figure(6, 4)
    x0, x1, y0, y1 = draw_snapshots(
        scratch.add_subplot(), model, rec, n_swing=n_swing, n_flight=n_flight, legend=False
    )
    w = 9.0
    h = min(max(w * (y1 - y0) / (x1 - x0) + 1.6, 3.0), 12.0)
    fig = new_figure(w, h)
    ax = fig.add_subplot()
    draw_snapshots(ax, model, rec, n_swing=n_swing, n_flight=n_flight)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        title = (
            f"{model.name}: stride period {rec.stride_period:.3f} s, "
            f"stride length {rec.stride_length:.3f} m"
        )
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_path)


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


def hand_to_hold(model, rec: StrideRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance of the swing hand from its next handhold over stride 0, up to the catch.

    For massless-arm models the hand is the virtual hand: the point at the arm's reach from
    the shoulder towards the next hold, so that hypot(dx, dy) = |hold - shoulder| - reach.

    Arguments:
        model: the chain.
        rec: its simulated stride(s) (`simulate_strides`).

    Returns:
        (t, dx, dy) (s, m, m) with dx = x_hold - x_hand and dy = 0 - y_hand (the hold is on
        the ceiling), both 0 at the catch.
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
    """Kinetic, potential (V = 0 at the ceiling) and total energy of every sample.

    Arguments:
        model: the chain.
        rec: its simulated stride(s) (`simulate_strides`).

    Returns:
        (T, V, E), each (N,) in J.
    """
    V = float(model.total_mass) * float(model.g) * np.asarray(rec.points["com"])[:, 1]
    E = np.asarray(rec.energy)
    return E - V, V, E


def plot_hand_distance(model, rec: StrideRecord, out_path) -> str:
    """(a) horizontal and vertical distance of the swing hand from its next handhold vs
    time up to the catch (which it reaches with zero slope); (b) kinetic, potential and
    total energy over stride 0.

    Arguments:
        model: the chain.
        rec: its simulated stride(s) (`simulate_strides`).
        out_path: the PNG file to write; None: return the figure (`jaxbrach.plot`).

    Returns:
        The file written (or the matplotlib Figure).
    """
    t, dx, dy = hand_to_hold(model, rec)
    ricochet = bool(np.any(rec.phase == FLIGHT))
    fig = new_figure(7.5, 6.5)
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
    return save_figure(fig, out_path)


# --------------------------------------------------------------------------- summary page
def plot_summary(
    items: Sequence[tuple],
    out_path,
    *,
    ncols: int | None = None,
    n_swing: int = 7,
    n_flight: int = 5,
) -> str:
    """A one-page PNG grid of snapshot panels.

    Arguments:
        items: a list of (title, model, rec) (`rec` from `simulate_strides`).
        out_path: the PNG file to write; None: return the figure.
        ncols: panels per row (default 2 up to four panels, else 3).
        n_swing: swing snapshots per panel.
        n_flight: flight snapshots per panel.

    Returns:
        The file written (or the matplotlib Figure).
    """
    items = list(items)
    if not items:
        raise ValueError("plot_summary needs at least one (title, model, rec) item")
    n = len(items)
    if ncols is None:
        ncols = min(n, 2 if n <= 4 else 3)
    nrows = int(np.ceil(n / ncols))
    fig = new_figure(5.0 * ncols, 3.6 * nrows + 0.6)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, (title, model, rec) in zip(axes, items):
        draw_snapshots(
            ax, model, rec, n_swing=n_swing, n_flight=n_flight, lw=2.0, legend=False, margin=0.08
        )
        ax.set_title(
            f"{title}\nT = {rec.stride_period:.3f} s, L = {rec.stride_length:.3f} m", fontsize=9
        )
        ax.tick_params(labelsize=7)
    for ax in axes[n:]:
        ax.set_axis_off()
    handles = [
        legend_line(C_MID, "mid-swing (t = 0, T)"),
        legend_line(C_RELEASE, "release"),
        legend_line(C_CATCH, "catch"),
        legend_line(C_SWING, "swing (equal time steps)"),
        legend_line(C_FLIGHT, "flight (equal time steps)"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return save_figure(fig, out_path)


def legend_line(color, label):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, lw=3, label=label)


def plot_search_map(energy, phase, labels, codes, out_path, *, solutions=None, title=None) -> str:
    """The energy x phase plane of a batched search, each guess coloured by the distinct
    gait it converged to; failures in grey shades by result code.

    Arguments:
        energy, phase: (N,) mid-swing kinetic energy (J) and phase atan2(rate1, rate2) (rad).
        labels: (N,) distinct-solution index per guess, -1 where none.
        codes: (N,) per-guess result codes (values of `jaxbrach.RESULTS`, names in
            `jaxbrach.SEARCH_CODES`).
        out_path: the PNG file to write; None: return the figure (`jaxbrach.plot`).
        solutions: optional list of solution dicts (for the legend: energy, stride length).
        title: the title.

    Returns:
        The file written (or the matplotlib Figure).
    """
    from ..solver.results import RESULT_NAMES, code

    energy, phase = np.asarray(energy), np.asarray(phase)
    labels, codes = np.asarray(labels), np.asarray(codes)
    fig = new_figure(8.0, 5.2)
    ax = fig.subplots()
    greys = {
        "newton_failed": "0.55",
        "out_of_range": "0.75",
        "no_release": "0.35",
        "no_section": "0.88",
        "not_finite": "k",
        "singular": "0.65",
    }
    others = [c for c in np.unique(codes) if c != 0 and RESULT_NAMES[int(c)] not in greys]
    for name, grey in [*greys.items(), *((RESULT_NAMES[int(c)], "0.45") for c in others)]:
        c = code(name)
        sel = (labels < 0) & (codes == c)
        if np.any(sel):
            ax.scatter(
                energy[sel],
                np.degrees(phase[sel]),
                s=10,
                c=grey,
                marker="s",
                label=f"{name} ({int(np.sum(sel))})",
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
    return save_figure(fig, out_path)


def _colormap(n: int):
    from matplotlib import colormaps

    return colormaps["tab10" if n <= 10 else "tab20"]
