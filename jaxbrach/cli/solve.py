"""`jaxbrach solve`: one gait by Newton."""

from __future__ import annotations

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    _add_gait_args,
    _check_gait_args,
    _emit,
    _fix_rates,
    _floats,
    _model,
    _progress,
)


def _summary(rep: dict) -> str:
    rates = ", ".join(f"{r:.13g}" for r in rep["rates"])
    lines = [
        f"{rep['model']} {rep['gait']}"
        + (f", release {rep['release_deg']:.6g}°" if rep["release_deg"] is not None else "")
        + (f", crossing {rep['crossing']}" if rep.get("crossing") else ""),
        f"  result:       {rep['result']}",
        f"  rates (1/s):  {rates}",
        f"  residual:     {rep['residual']:.3e}   ({rep['iterations']} Newton steps)",
        f"  section time: {rep['section_time']:.12g} s",
    ]
    if rep["converged"]:
        lines += [
            f"  stride:       {rep['stride_length']:.12g} m in {rep['stride_period']:.12g} s",
            f"  energy:       {rep['energy']:.12g} J (relative drift {rep['energy_drift']:.1e})",
            f"  catch speed:  {rep['catch_speed']:.1e} m/s; periodicity error over "
            f"{rep['strides_simulated']} strides {rep['periodicity_error']:.1e}",
            f"  family:       {rep['family_dimension']}-dimensional (0: an isolated gait)",
        ]
    return "\n".join(lines)


def cmd_solve(args) -> int:
    from ..analysis.report import solution_report
    from ..files.solution import save_solution
    from ..gait.shooting import Gait
    from ..solver.solve import solve

    model = _model(args.model, args.set)
    _check_gait_args(args)
    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    guess = _floats(args.guess, "--guess")
    if len(guess) != model.n:
        raise BadInput(
            f"{model.name} needs {model.n} rates in --guess ({', '.join(model.link_names)}), "
            f"got {len(guess)}"
        )
    fixed = _fix_rates(args.fix_rate, model.n)
    for i, v in fixed.items():
        guess[i] = v
    gait = Gait(args.gait, crossing=args.crossing or 1)
    try:
        sol = solve(
            model,
            gait,
            guess,
            release_deg=args.release,
            fix_rates=tuple(sorted(fixed)),
            free_release=args.free_release,
        )
    except ValueError as e:
        raise BadInput(str(e)) from None
    rep = solution_report(model, gait, sol, strides=args.strides)
    rep["family_dimension"], rep["family_singular_values"] = None, None
    if rep["converged"]:
        from ..analysis.family import family_dimension

        rep["family_dimension"], rep["family_singular_values"] = family_dimension(
            model, gait, sol.params
        )
    if args.save:
        save_solution(args.save, model, gait, rep)
        _progress(f"saved {args.save}")
    _emit(rep, args.json, _summary(rep))
    return EXIT_OK if rep["converged"] else EXIT_FAILED


def add_parser(sub) -> None:
    """Register `jaxbrach solve`."""

    sp = sub.add_parser(
        "solve",
        help="solve one gait by Newton from a guess of the mid-swing rates",
        description="Newton on the symmetry conditions from a guess of the rates at the "
        "symmetric mid-swing state (all angles 0). Exit 0 converged, 1 not converged, "
        "2 bad input.",
    )
    _add_gait_args(sp)
    sp.add_argument(
        "--guess",
        required=True,
        metavar="R1,R2,...",
        help="initial rates (1/s), one per link, MODELS.md order",
    )
    sp.add_argument(
        "--free-release",
        action="store_true",
        help="solve for the release angle too (fix a rate instead)",
    )
    sp.add_argument(
        "--fix-rate",
        action="append",
        metavar="I=VALUE",
        help="hold rate I (1-based) at VALUE; repeatable",
    )
    sp.add_argument(
        "--strides", type=int, default=3, help="strides simulated for verification (default 3)"
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--save", metavar="FILE", help="write a solution file (JSON)")
    sp.set_defaults(func=cmd_solve)
