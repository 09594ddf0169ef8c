"""`jaxbrach solve`: one gait by Newton (and, with `--sensitivity`, its derivatives with
respect to named model parameters)."""

from __future__ import annotations

from .common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    add_gait_args,
    build_model,
    check_gait_args,
    emit,
    parse_fix_rates,
    parse_floats,
    status_line,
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
            f"{_strides(_checked_strides(rep))} {rep['periodicity_error']:.1e}",
            f"  family:       {_family_words(rep['family_dimension'])}",
            "  verified:     " + _verified_line(rep),
        ]
    if rep.get("sensitivity"):
        lines += _sensitivity_table(rep["sensitivity"], len(rep["rates"]), rep["gait"])
    return "\n".join(lines)


def _family_words(dimension) -> str:
    """What the family dimension of a gait means, for its number."""
    if dimension == 0:
        return "0-dimensional (an isolated gait)"
    if dimension == 1:
        return "1-dimensional (a one-parameter family of gaits)"
    return f"{dimension}-dimensional (a {dimension}-parameter family of gaits)"


def _checked_strides(rep: dict) -> int:
    """The strides the verification measured (those before a divergence)."""
    return rep["verified_strides"] if rep.get("divergence") else rep["strides_simulated"]


def _verified_line(rep: dict) -> str:
    """The summary's verdict: yes, yes until an unstable gait's round-off diverged, or NO."""
    if not rep["verified"]:
        return "NO: " + "; ".join(rep["violations"])
    div = rep.get("divergence")
    if not div:
        return "yes (the checks of docs/physics.md)"
    return (
        f"yes (the checks of docs/physics.md, over {_strides(rep['verified_strides'])}); then "
        f"stride {div['stride']} failed ({div['what']}) as the round-off grew "
        f"x{div['growth_per_stride']:.3g} per stride: the gait amplifies deviations "
        "(`jaxbrach stability` says how: its multipliers, or a non-smooth catch)"
    )


def _strides(k: int) -> str:
    return f"{k} stride" if k == 1 else f"{k} strides"


def _sensitivity_table(sens: dict, n: int, gait: str) -> list[str]:
    """The text table of `--sensitivity`: one row per parameter, per unit of it (SI)."""
    heads = [f"d rate {i + 1}" for i in range(n)]
    heads += ["d rel (deg)"] if gait == "ricochet" else []
    heads += ["d period", "d stride", "d energy"]
    width = max(12, *(len(name) for name in sens))
    lines = [
        "  sensitivity (per unit of the parameter; rates 1/s, period s, stride m, energy J;"
        " held values 0):",
        "    " + "parameter".ljust(width) + "".join(f"{h:>13}" for h in heads),
    ]
    for name, d in sens.items():
        vals = list(d["rates"]) + ([d["release_deg"]] if gait == "ricochet" else [])
        vals += [d["period"], d["stride_length"], d["energy"]]
        lines.append("    " + name.ljust(width) + "".join(f"{v:>13.5e}" for v in vals))
    return lines


def _sensitivity_names(model, args):
    """The `--sensitivity` names, checked against the model's (None: not asked for)."""
    if args.sensitivity is None:
        return None
    from ..stability.sensitivity import check_parameter_names

    try:
        return check_parameter_names(model, args.sensitivity)
    except ValueError as e:
        raise BadInput(f"--sensitivity: {e}") from None


def _add_sensitivity(rep: dict, model, gait, sol, names, fixed, free_release: bool) -> None:
    """rep["sensitivity"] of a converged gait (None where it did not converge).

    Raises:
        BadInput: a singular Jacobian (a family not held, a fold), with the reason.
    """
    from ..stability.sensitivity import sensitivity

    rep["sensitivity"] = None
    if not rep["converged"]:
        return
    try:
        sens = sensitivity(
            model, gait, sol, names, fix_rates=tuple(sorted(fixed)), free_release=free_release
        )
    except ValueError as e:
        raise BadInput(f"--sensitivity: {e}") from None
    rep["sensitivity"] = sens.to_dict()


def cmd_solve(args) -> int:
    from ..files.solution import save_solution
    from ..gait.gaits import Gait
    from ..judge.report import preload_report, solution_report
    from ..solver.solve import solve
    from ..stability.family import preload_family_dimension

    model = build_model(args.model, args.set)
    check_gait_args(args)
    if args.strides < 1:
        raise BadInput(f"--strides must be >= 1, got {args.strides}")
    guess = parse_floats(args.guess, "--guess")
    if len(guess) != model.n:
        raise BadInput(
            f"{model.name} needs {model.n} rates in --guess ({', '.join(model.link_names)}), "
            f"got {len(guess)}"
        )
    fixed = parse_fix_rates(args.fix_rate, model.n)
    names = _sensitivity_names(model, args)
    for i, v in fixed.items():
        guess[i] = v
    gait = Gait(args.gait, crossing=args.crossing or 1)
    preload_report(model, gait)  # loaded on another thread while Newton runs
    preload_family_dimension(model, gait)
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
    family = (None, None)
    if bool(sol.converged):  # before the report: its program loads on this thread while
        from ..stability.family import family_dimension  # the stride map's loads on the other

        family = family_dimension(model, gait, sol.params)
    rep = solution_report(model, gait, sol, strides=args.strides)
    rep["family_dimension"], rep["family_singular_values"] = family
    if names is not None:
        _add_sensitivity(rep, model, gait, sol, names, fixed, args.free_release)
    if args.save:
        save_solution(args.save, model, gait, rep)
        status_line(f"saved {args.save}")
    emit(rep, args.json, _summary(rep), environment=True)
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
    add_gait_args(sp)
    sp.add_argument(
        "--guess",
        required=True,
        metavar="R1,R2,...",
        help="initial rates (1/s), one per link, in the link order of docs/physics.md",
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
    sp.add_argument(
        "--sensitivity",
        metavar="NAME[,NAME...]",
        help="derivatives of the rates, release, period, stride length and energy with "
        "respect to named model parameters (`jaxbrach params MODEL`), per unit of each (SI; "
        "release in degrees), by the implicit function theorem; held rates (and a held "
        "release) have sensitivity 0; exit 2 where the Jacobian is singular",
    )
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--save", metavar="FILE", help="write a solution file (JSON)")
    sp.set_defaults(func=cmd_solve)
