"""`jaxbrach simulate`: a saved gait simulated stride after stride on the stride map."""

from __future__ import annotations

import math

from .common import EXIT_FAILED, EXIT_OK, BadInput, _emit


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _summary(doc: dict) -> str:
    rel = f", release {doc['release_deg']:.6g}°" if doc["release_deg"] is not None else ""
    lines = [
        f"{doc['model']} {doc['gait']}{rel}: {len(doc['strides'])} stride(s), "
        f"outcome {doc['outcome']}",
        f"  {'#':>2}  {'energy (J)':>14}  {'catch v':>8}  {'catch t':>9}  {'stride (m)':>12}  "
        f"{'period. err':>11}  notes",
    ]
    for i, s in enumerate(doc["strides"], 1):
        notes = [k for k in ("missed", "fell") if s[k]]
        if s["status"] != "successful":
            notes.append(s["status"])
        lines.append(
            f"  {i:>2}  {_fmt(s['energy'], '14.9f')}  {_fmt(s['catch_speed'], '8.1e')}  "
            f"{_fmt(s['catch_time'], '9.6f')}  {_fmt(s['stride_length'], '12.9f')}  "
            f"{_fmt(s['periodicity_error'], '11.1e')}  {' '.join(notes)}"
        )
    if doc["result"] != "simulated":
        lines.append(f"  {doc['result']}")
    return "\n".join(lines)


def cmd_simulate(args) -> int:
    from ..analysis.simulation import finite_or_none, simulate_gait
    from ..files.solution import load_solution

    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    try:
        model, gait, doc = load_solution(args.file)
    except ValueError as e:
        raise BadInput(str(e)) from None
    rates = doc.get("rates")
    if (
        not isinstance(rates, list)
        or len(rates) != model.n
        or not all(isinstance(r, int | float) and math.isfinite(r) for r in rates)
    ):
        raise BadInput(f"{args.file}: needs {model.n} finite rates for {model.name}, got {rates!r}")
    release_deg = doc.get("release_deg") if gait.ricochet else None
    if gait.ricochet and not (isinstance(release_deg, int | float) and 0 < release_deg < 180):
        raise BadInput(f"{args.file}: a ricochet gait needs release_deg in (0, 180)")
    sim = simulate_gait(
        model,
        gait,
        [float(r) for r in rates],
        math.radians(release_deg) if gait.ricochet else None,
        strides=args.strides,
    )
    out = {
        "model": model.name,
        "gait": gait.kind,
        "release_deg": release_deg,
        "crossing": gait.crossing if not gait.ricochet else None,
        "rates": [float(r) for r in rates],
        "strides": [{k: finite_or_none(v) for k, v in s.items()} for s in sim.strides],
        "outcome": sim.outcome,
        "result": sim.result,
        "strides_requested": args.strides,
    }
    _emit(out, args.json, _summary(out))
    return EXIT_OK if sim.ok else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach simulate`."""

    sp = sub.add_parser(
        "simulate",
        help="simulate a saved gait stride after stride (catches located as events)",
        description="Simulate a gait from a solution file stride after stride on the whole-"
        "stride map: the catch located as an event (not assumed by symmetry), the hands "
        "swapped, each stride ending at the next theta_1 = 0 crossing. Outcome: periodic "
        "(every stride within 1e-7 of the gait), missed, fell or bounded. Exit 0 when the "
        "simulation ran, 1 if the integration failed, 2 bad input.",
    )
    sp.add_argument("file", metavar="FILE", help="a solution file (`jaxbrach solve --save`)")
    sp.add_argument("--strides", type=int, default=3, help="strides to simulate (default 3)")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.set_defaults(func=cmd_simulate)
