"""Floquet multipliers along a family: |mu| and arg mu against the family's parameter."""

from __future__ import annotations

import numpy as np

from .poses import new_figure, save_figure

KIND_COLORS = {"elliptic": "tab:blue", "parabolic": "tab:orange", "hyperbolic": "crimson"}


def _points(along: list):
    """(param, |mu|, arg mu in degrees, kind) per multiplier of every point."""
    rows = []
    for a in along:
        for re, im in a.get("multipliers") or []:
            m = complex(re, im)
            rows.append((a["param"], abs(m), float(np.degrees(np.angle(m))), a["kind"]))
    return rows


def plot_floquet(doc: dict, out_path) -> str:
    """floquet.png of `floquet_along`'s object: |mu| (top, log scale) and arg mu (bottom,
    degrees) against the parameter, coloured by the point's kind; changes of kind marked
    by dashed lines (`transitions`).

    Arguments:
        doc: the `floquet_along` result (`jaxbrach stability --along BRANCH --json`).
        out_path: the PNG file to write.

    Returns:
        The file written.
    """
    fig = new_figure(7, 6)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    rows = _points(doc["along"])
    for kind, color in KIND_COLORS.items():
        sel = [r for r in rows if r[3] == kind]
        if sel:
            p, mag, arg, _ = zip(*sel, strict=True)
            ax1.plot(p, mag, ".", color=color, ms=5, label=kind)
            ax2.plot(p, arg, ".", color=color, ms=5)
    ax1.axhline(1.0, color="k", lw=0.6)
    if rows:
        ax1.set_yscale("log")
    for t in doc.get("transitions", []):
        for ax in (ax1, ax2):
            ax.axvline(t["param"], color="k", ls="--", lw=0.8)
        ax1.annotate(
            f"{t['from']} -> {t['to']}\n{t['param']:.4g}",
            (t["param"], 1.0),
            textcoords="offset points",
            xytext=(4, 6),
            fontsize=7,
        )
    unit = " (deg)" if doc.get("param_units") == "deg" else ""
    ax2.set_xlabel(f"{doc['param_name']}{unit}")
    ax1.set_ylabel("|mu|")
    ax2.set_ylabel("arg mu (deg)")
    ax2.set_ylim(-185, 185)
    ax2.set_yticks([-180, -90, 0, 90, 180])
    if rows:
        ax1.legend(loc="best", fontsize=8)
    fig.suptitle(
        f"{doc['model']} {doc['gait']}: Floquet multipliers of the stride map", fontsize=10
    )
    return save_figure(fig, out_path)
