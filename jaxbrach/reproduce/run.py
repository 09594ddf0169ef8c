"""The main job: solve every published gait (docs/published-gaits.md) from 3-digit guesses."""

from __future__ import annotations

import math
import os
import time

import numpy as np

from ..files.solution import save_solution
from ..gait.gaits import Gait
from ..hybrid.phases import precise
from ..judge.report import preload_report, solution_report
from ..model.builders import get_model
from ..model.closed_form import point_mass_continuous, point_mass_ricochet
from ..solver.solve import solve
from .published import PUBLISHED, Published, digits_between, digits_matched, significant_digits


def closed_form(pub: Published, model) -> dict:
    arm, mass, g = float(model.arm_reach), float(model.total_mass), float(model.g)
    rate = pub.values[0]
    if pub.gait == "continuous":
        return point_mass_continuous(rate, arm, mass, g)
    return point_mass_ricochet(rate, math.radians(pub.release_deg), arm, mass, g)


def gibbon_columns(report: dict) -> dict:
    """The gibbon-likeness of a solve-style report as row keys: `gibbon_like`, `gibbon_score`
    and `because` (the failed criteria; `judge.gibbon`); None where not converged."""
    return {k: report.get(k) for k in ("gibbon_like", "gibbon_score", "because")}


def preload_reports(pubs) -> None:
    """Have the report programs of every gait of `pubs` built (or loaded) on the background
    preload thread (`judge.report.preload_report`; XLA compiles with Python's lock
    released) while the caller builds and runs the solves: `reproduce` and the tests'
    shared reproduction call it before `reproduce_one`.  Without the compilation cache it
    does nothing."""
    for pub in pubs:
        preload_report(get_model(pub.model), Gait(pub.gait))


def reproduce_one(pub: Published, strides: int = 3) -> tuple[dict, tuple]:
    """Solve one published gait; returns (row, (model, gait, solution report))."""
    t0 = time.perf_counter()
    model = get_model(pub.model)
    gait = Gait(pub.gait)
    kw = dict(release_deg=pub.release_deg, fix_rates=pub.fix_rates)
    sol_default = solve(model, gait, pub.guess(), **kw)
    sol = solve(model, gait, np.asarray(sol_default.params[: model.n]), integrator=precise(), **kw)
    report = solution_report(model, gait, sol, strides)
    rates = report["rates"]
    row = {
        "model": pub.model,
        "gait": pub.gait,
        "release_deg": pub.release_deg,
        "crossing": report["crossing"],
        "guess": pub.guess(),
        "published_rates": pub.values,
        "published_text": list(pub.rates),
        "rates": rates,
        "digits_matched": digits_matched(rates, pub),
        "digits_printed": min(
            (significant_digits(t) for i, t in enumerate(pub.rates) if i not in pub.fix_rates),
            default=16,  # every rate held fixed (point mass): compared with the closed form
        ),
        "converged_digits": digits_between(np.asarray(sol_default.params), np.asarray(sol.params)),
        "converged": report["converged"],
        "residual": report["residual"],
        "energy_drift": report["energy_drift"],
        "catch_speed": report["catch_speed"],
        "periodicity_error": report["periodicity_error"],
        "stride_length": report["stride_length"],
        "stride_period": report["stride_period"],
        "note": pub.note,
        **gibbon_columns(report),
    }
    if pub.model == "point-mass":
        cf = closed_form(pub, model)
        row["closed_form"] = cf
        row["closed_form_digits"] = digits_between(
            [report["section_time"], report["stride_length"]],
            [cf["section_time"], cf["stride_length"]],
        )
    row["seconds"] = time.perf_counter() - t0
    return row, (model, gait, report)


def ok(row: dict) -> bool:
    """Whether a reproduced row meets the bar (converged, verified, digits)."""
    if not row["converged"] or row["residual"] > 1e-10:
        return False
    if row["energy_drift"] is None or row["energy_drift"] > 1e-9:
        return False
    if row.get("published_rates") is None:  # a gait reached by homotopy, not published
        return True
    if row["model"] == "point-mass":
        return row["closed_form_digits"] >= 10
    if row["model"] == "three-link":
        return row["digits_matched"] >= 6
    if row["model"] == "five-link":
        return row["digits_matched"] >= 2
    return row["digits_matched"] >= row["digits_printed"] - 1


def reproduce(
    out_dir: str | None = None,
    strides: int = 3,
    progress=None,
    figures: bool = True,
    by_homotopy: bool = True,
    only: tuple[str, ...] | None = None,
) -> dict:
    """Solve every published gait; write solution files (and figures) to `out_dir`.  With
    `by_homotopy`, add the three- and five-link gaits reached by homotopy from a two-link
    gait (`reproduce/homotopy.py`).  `only`: the gaits of these models alone (names of
    `PUBLISHED`; the homotopy runs when it names three-link or five-link)."""
    rows, files, solved = [], [], []
    if only is not None:
        unknown = sorted(set(only) - {pub.model for pub in PUBLISHED})
        if unknown:
            raise ValueError(f"no published gait of {', '.join(unknown)}")
        by_homotopy = by_homotopy and bool({"three-link", "five-link"} & set(only))
    selected = [pub for pub in PUBLISHED if only is None or pub.model in only]
    preload_reports(selected)
    for pub in selected:
        if progress:
            progress(f"solving {pub.model} {pub.gait} ...")
        row, (model, gait, report) = reproduce_one(pub, strides)
        row["ok"] = ok(row)
        rows.append(row)
        solved.append((pub, model, gait, report))
        if out_dir:
            name = f"{pub.model}-{pub.gait}.json"
            files.append(save_solution(os.path.join(out_dir, name), model, gait, report))
    if by_homotopy:
        from .homotopy import reproduce_by_homotopy

        for row, (model, gait, report) in reproduce_by_homotopy(strides, progress):
            if only is not None and model.name not in only:
                continue
            row.update(gibbon_columns(report))
            row["ok"] = ok(row)
            rows.append(row)
            if out_dir:
                name = f"{model.name}-{gait.kind}-homotopy.json"
                files.append(save_solution(os.path.join(out_dir, name), model, gait, report))
    if out_dir and figures:
        files += write_figures(out_dir, solved, progress)
    return {"rows": rows, "files": files, "all_ok": all(r["ok"] for r in rows)}


def write_figures(out_dir, solved, progress=None) -> list[str]:
    """Snapshot figure of every gait, the five-link animation and a summary page."""
    try:
        from .. import viz as _plot
    except ImportError:  # plotting not available
        return []
    from ..judge.report import record_from_solution

    files, items = [], []
    for pub, model, gait, report in solved:
        if not report["converged"]:
            continue
        rec = record_from_solution(model, gait, report, strides=2)
        stem = os.path.join(out_dir, f"{pub.model}-{pub.gait}")
        files.append(
            _plot.plot_snapshots(model, rec, stem + ".png", title=f"{pub.model} {pub.gait}")
        )
        items.append((f"{pub.model} {pub.gait}", model, rec))
        if pub.model == "five-link":
            if progress:
                progress("animating five-link ...")
            files.append(_plot.plot_hand_distance(model, rec, stem + "-hand.png"))
            files.append(_plot.animate(model, rec, stem + ".gif", fps=20))
    if items:
        files.append(_plot.plot_summary(items, os.path.join(out_dir, "summary.png")))
    return files


def _gibbon_cell(row: dict) -> str:
    if row.get("gibbon_like") is None:
        return "-"
    return f"{'yes' if row['gibbon_like'] else 'no'} {row['gibbon_score']:.2f}"


def format_table(result: dict) -> str:
    """Published vs. found rates, one block per gait."""
    lines = [
        f"{'model':<11} {'gait':<10} {'release':>7}  {'digits':>6}  {'residual':>8}  "
        f"{'E drift':>8}  {'catch v':>8}  {'period':>9}  {'stride':>8}  {'gibbon':>9}  {'s':>5}"
    ]
    lines.append("-" * len(lines[0]))
    for r in result["rows"]:
        rel = "" if r["release_deg"] is None else f"{r['release_deg']:.1f}°"
        by = " (homotopy)" if r.get("reached_by") == "homotopy" else ""
        dig = r.get("closed_form_digits", r["digits_matched"])
        fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
        mark = "" if r["ok"] else "   <-- FAILED"
        lines.append(
            f"{r['model']:<11} {r['gait']:<10} {rel:>7}  {dig:>6}  {r['residual']:8.1e}  "
            f"{fmt(r['energy_drift'], '8.1e')}  {fmt(r['catch_speed'], '8.1e')}  "
            f"{fmt(r['stride_period'], '9.6f')}  {fmt(r['stride_length'], '8.5f')}  "
            f"{_gibbon_cell(r):>9}  {r['seconds']:5.1f}{mark}{by}"
        )
        if r.get("route"):
            lines.append("    route:     " + r["route"])
        lines.append("    published: " + (", ".join(r["published_text"]) or "-"))
        lines.append("    found:     " + ", ".join(f"{v:.14g}" for v in r["rates"]))
        if r.get("because"):
            lines.append("    not gibbon-like: " + ", ".join(r["because"]))
        if "closed_form" in r:
            cf = r["closed_form"]
            lines.append(
                f"    closed form: section time {cf['section_time']:.14g} s, stride "
                f"{cf['stride_length']:.14g} m"
            )
    lines.append("")
    lines.append(
        "digits: significant digits of the solved rates matching the published ones (point "
        "mass: section time and stride length vs. the closed form); period in s, stride in m; "
        "gibbon: gibbon-like or not, and the score (>= 0.5 exactly when gibbon-like; "
        "jaxbrach.gibbon_likeness)."
    )
    return "\n".join(lines)
