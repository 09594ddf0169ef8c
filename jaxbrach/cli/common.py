"""Shared pieces of the command line: bad input, numbers, output, model and gait arguments."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM: the partial result written (128 + SIGINT)
NO_RESUME = (
    "Ctrl-C or SIGTERM writes what was done so far, marked partial, and exits 130 (no "
    "resume: rerun to finish)."
)


class BadInput(Exception):
    """Bad input at the CLI edge: exit 2 with a one-line message."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise BadInput(f"{message} (see `{self.prog} --help`)")


def parse_floats(text: str, what: str) -> list[float]:
    """The comma-separated numbers of the flag `what`; an empty field (`1.55,,11.7`, a
    trailing comma) is refused, not dropped: it is a number left out."""
    if not text.strip():
        raise BadInput(f"{what} is empty")
    fields = text.split(",")
    empty = next((k for k, x in enumerate(fields, 1) if not x.strip()), None)
    if empty is not None:
        raise BadInput(
            f"{what}: field {empty} of {text!r} is empty (give one number per field, "
            "separated by commas)"
        )
    try:
        vals = [float(x) for x in fields]
    except ValueError:
        raise BadInput(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise BadInput(f"{what} must be finite numbers, got {text!r}")
    return vals


def emit(obj: dict, as_json: bool, text: str, environment: bool = False) -> None:
    """Print one JSON object (non-finite numbers as null: docs/json.md, "Conventions") or the
    readable text;
    `environment`: the JSON also says the library versions and the device (a result)."""
    if as_json:
        from ..files.solution import json_ready

        if environment:
            from .environment import environment as env

            obj = {**obj, "environment": env()}

        print(json.dumps(json_ready(obj), allow_nan=False))
    else:
        print(text)


def emit_interrupted(
    obj: dict, as_json: bool, text: str, line: str, progress_open: bool = False
) -> int:
    """Ctrl-C or SIGTERM (`infra.interrupt.interrupts_raised`): print the partial
    result `obj` (marked `"partial": true`) as `emit` does, then `line` on stderr (one
    line; `progress_open`: a progress line (\\r) is to be ended first), and return
    EXIT_INTERRUPTED."""
    emit({**obj, "partial": True}, as_json, text, environment=True)
    if progress_open:
        sys.stderr.write("\n")
    status_line(f"jaxbrach: interrupted: {line}")
    return EXIT_INTERRUPTED


def status_line(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def build_model(name, sets=None):
    """The embedded model `name` with the `--set NAME=VALUE` items applied."""
    from ..model.builders import get_model

    try:
        return get_model(name, parse_sets(sets))
    except ValueError as e:
        raise BadInput(str(e)) from None


def parse_sets(items) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise BadInput(f"--set takes NAME=VALUE (see `jaxbrach params MODEL`), got {item!r}")
        if name.strip() in out:  # not the last one silently: which was meant?
            raise BadInput(f"--set {name.strip()} is given twice; give each parameter once")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise BadInput(
                f"--set {name.strip()}: the value must be a number, got {value!r}"
            ) from None
        if not math.isfinite(out[name.strip()]):
            raise BadInput(f"--set {name.strip()}: the value must be finite, got {value!r}")
    return out


def add_set_arg(sp) -> None:
    """--set NAME=VALUE (repeatable): a named physical parameter of the model."""
    sp.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="set a named model parameter (SI; names: `jaxbrach params MODEL`); repeatable",
    )


def parse_fix_rates(items, n) -> dict[int, float]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise BadInput(f"--fix-rate takes I=VALUE (1-based rate index), got {item!r}")
        i, v = item.split("=", 1)
        try:
            idx, val = int(i), float(v)
        except ValueError:
            raise BadInput(f"--fix-rate takes I=VALUE (1-based rate index), got {item!r}") from None
        if not 1 <= idx <= n:
            raise BadInput(f"--fix-rate index {idx} out of range: this model has rates 1..{n}")
        if not math.isfinite(val):
            raise BadInput(f"--fix-rate value must be finite, got {v!r}")
        out[idx - 1] = val
    return out


def check_release_flag(value, flag: str) -> None:
    """A release angle given in degrees through `flag` (--release, --via-release, --to):
    refused out of (0, 180) (exit 2), and a value below 2 degrees warned about as
    radians-like, once, in the flag's words (the library's own warning, which names its
    argument, silenced on every thread)."""
    if value is None:
        return
    if not (math.isfinite(value) and 0 < value < 180):
        raise BadInput(f"{flag} must be in (0, 180) degrees, got {value}")
    from ..gait.angles import ReleaseUnitWarning, radians_in_degrees_slot

    hint = radians_in_degrees_slot(value, flag)
    if hint is not None:
        status_line(f"jaxbrach: warning: {hint}")
        warnings.filterwarnings("ignore", category=ReleaseUnitWarning)


def check_to_flag(args) -> None:
    """`continue`'s --to in the flag's words: finite, and for --param release an angle in
    degrees (`check_release_flag`)."""
    if args.to is not None and not math.isfinite(args.to):
        raise BadInput(f"--to must be a finite number, got {args.to}")
    if args.param == "release":
        check_release_flag(args.to, "--to")


def check_gait_args(args):
    if args.gait == "ricochet":
        if args.release is None:
            raise BadInput("the ricochet gait needs --release DEG (release angle, 0 < DEG < 180)")
        check_release_flag(args.release, "--release")
    elif args.release is not None:
        raise BadInput("--release applies to --gait ricochet only")
    if args.crossing is not None and args.crossing < 1:
        raise BadInput(f"--crossing must be >= 1, got {args.crossing}")
    if args.crossing is not None and args.gait == "ricochet" and args.crossing != 1:
        raise BadInput("--crossing applies to --gait continuous only")


def parse_box(text, n):
    pairs = []
    for part in text.split(","):
        try:
            lo, hi = (float(v) for v in part.split(":"))
        except ValueError:
            raise BadInput(
                f"--box takes LO:HI,LO:HI,... (one pair per rate), got {text!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise BadInput(f"--box pairs need finite LO < HI, got {part!r}")
        pairs.append((lo, hi))
    if len(pairs) != n:
        raise BadInput(f"--box needs {n} LO:HI pairs (one per rate), got {len(pairs)}")
    return pairs


def add_gait_args(sp) -> None:
    """MODEL, --gait, --release, --crossing: shared by the commands that solve gaits."""
    from .names import GAIT_NAMES as GAITS
    from .names import MODEL_NAMES as MODELS

    sp.add_argument("model", metavar="MODEL", help="one of: " + ", ".join(MODELS))
    sp.add_argument("--gait", required=True, choices=GAITS)
    sp.add_argument(
        "--release",
        type=float,
        metavar="DEG",
        help="ricochet release angle theta_rel (degrees), held fixed",
    )
    sp.add_argument(
        "--crossing",
        type=int,
        metavar="K",
        help="continuous contact: section at the K-th crossing (default 1)",
    )
    add_set_arg(sp)


FILE_OUT_COMMANDS = ("plot", "animate")  # their --out is a file; every other --out a folder


def _check_writable(path: str, flag: str, folder: bool) -> None:
    """Refuse, before any work, an output path that cannot be written: one under a regular
    file, in a folder we may not write, a folder where a file is asked for or the reverse.
    A missing folder is fine (it is created when written)."""
    p = os.path.abspath(path)
    if os.path.exists(p):
        if folder and not os.path.isdir(p):
            raise BadInput(f"{flag} {path}: is a file, not a folder")
        if not folder and os.path.isdir(p):
            raise BadInput(f"{flag} {path}: is a folder; give a file name")
        if not os.access(p if folder else os.path.dirname(p), os.W_OK):
            raise BadInput(f"{flag} {path}: not writable (permission denied)")
        return
    parent = os.path.dirname(p)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise BadInput(f"{flag} {path}: cannot be created, {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK):
        raise BadInput(f"{flag} {path}: cannot be created in {parent} (permission denied)")


def check_output_paths(args) -> None:
    """`_check_writable` for the output flags of the parsed command (--out, --save, --hand)."""
    out = getattr(args, "out", None)
    if out:
        _check_writable(out, "--out", folder=args.command not in FILE_OUT_COMMANDS)
    for flag in ("save", "hand"):
        value = getattr(args, flag, None)
        if value:
            _check_writable(value, f"--{flag}", folder=False)


def check_input_paths(args) -> None:
    """The input files of the parsed command (FILE, --along, continue's FILE...) exist and
    can be read, checked before JAX starts (`files.reading.check_readable`: one line)."""
    from ..files.reading import check_readable

    try:
        for attr, what in (("file", "solution"), ("along", "branch")):
            value = getattr(args, attr, None)
            if isinstance(value, str):
                check_readable(value, what)
        for value in getattr(args, "files", None) or []:  # continue: files or folders
            if not os.path.isdir(value):
                check_readable(value, "solution")
    except ValueError as e:
        raise BadInput(str(e)) from None


def solve_hint(model, gait, rates, release_deg) -> str:
    """The `jaxbrach solve` command that makes a start that is not a gait one (for the
    refusals of `simulate`, `stability`, `plot` and `animate`)."""
    rel = f" --release {release_deg:g}" if release_deg is not None else ""
    guess = ",".join(f"{float(r):.6g}" for r in rates)
    return (
        f"solve it first (jaxbrach solve {model.name} --gait {gait.kind} --guess {guess}{rel} "
        "--save FILE)"
    )


def load_gait_file(path):
    """(model, gait, rates, release_deg or None, document) of a solution file, its fields
    checked on load (`files.solution.check_fields`); a bad file is `BadInput`."""
    from ..files.solution import load_solution

    try:
        model, gait, doc = load_solution(path)
    except ValueError as e:
        raise BadInput(str(e)) from None
    release_deg = float(doc["release_deg"]) if gait.ricochet else None
    return model, gait, [float(r) for r in doc["rates"]], release_deg, doc
