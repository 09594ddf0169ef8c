"""The `jaxbrach` command line (docs/cli.md, docs/json.md): parser, dispatch, exit codes."""

from __future__ import annotations

import argparse
import os
import sys

from . import (
    continuation,
    devices,
    figures,
    homotopy,
    params,
    reproduce,
    search,
    simulate,
    solve,
    stability,
)
from .common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, BadInput, Parser, check_output_paths
from .names import GAIT_NAMES, MODEL_NAMES


def build_parser() -> argparse.ArgumentParser:
    """The `jaxbrach` argument parser, one subparser per command.

    Returns:
        The parser.
    """
    MODELS, GAITS = MODEL_NAMES, GAIT_NAMES
    p = Parser(
        prog="jaxbrach",
        description="Find collisionless periodic brachiation gaits of planar ape models "
        "(JAX differentiable shooting). Angles on the command line are in degrees, "
        "everything else SI.",
        epilog="Models: " + ", ".join(MODELS) + ". Gaits: " + ", ".join(GAITS) + ". "
        "Start with `jaxbrach reproduce`.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    for command in (
        params,
        solve,
        reproduce,
        search,
        continuation,
        homotopy,
        figures,
        simulate,
        stability,
        devices,
    ):
        command.add_parser(sub)
    return p


# the short commands whose stored programs are loaded ahead (`infra.ahead`), except with
# --distributed (continue, simulate): a process must touch no device before it joins its
# cluster (tests/test_distributed.py)
_AHEAD_COMMANDS = ("solve", "stability", "simulate", "plot", "animate", "continue", "homotopy")


def _ahead_tag(argv: list[str]) -> str:
    """The command line with its numbers blanked out (`--guess 1,-2` and `--guess 3,4` run the
    same programs): the key of its hint of programs to load ahead."""

    def blank(token: str) -> str:
        head, eq, value = token.rpartition("=")
        try:
            [float(v) for v in value.split(",")]
        except ValueError:
            return token
        return f"{head}{eq}#"

    return " ".join(blank(t) for t in argv)


def _fix_negative_values(argv: list[str]) -> list[str]:
    """Let `--guess -1.5,2` work (argparse would read `-1.5,2` as an option)."""
    out, i = [], 0
    value_opts = {"--guess", "--energy", "--box", "--fix-rate", "--release", "--to"}
    while i < len(argv):
        a = argv[i]
        if (
            a in value_opts
            and i + 1 < len(argv)
            and argv[i + 1].startswith("-")
            and len(argv[i + 1]) > 1
            and (argv[i + 1][1].isdigit() or argv[i + 1][1] == ".")
        ):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = _fix_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_BAD_INPUT
        check_output_paths(args)
        if getattr(args, "uses_jax", True):  # `params` is a lookup: no jax imported
            from ..infra.cache import enable_compilation_cache

            enable_compilation_cache()
        early = args.command in _AHEAD_COMMANDS and not getattr(args, "distributed", False)
        tag = _ahead_tag(argv) if early else None
        if tag is not None:  # before the imports of the command: see infra.ahead
            from ..infra import ahead

            ahead.start(tag)
        func = args.func
        if getattr(args, "distributed", False):  # joins its cluster before any JAX computation
            from .cluster_jobs import DISTRIBUTED

            func = DISTRIBUTED[args.command]
        rc = func(args)
        if tag is not None and rc in (EXIT_OK, EXIT_FAILED):
            from ..infra import ahead

            ahead.remember(tag)
        return rc
    except BadInput as e:
        print(f"jaxbrach: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("jaxbrach: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `jaxbrach ... | head`: the reader left; not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK


def entry() -> None:
    """The `jaxbrach` console script: `main`, then exit without tearing the interpreter down.

    A process that has used JAX spends ~0.3-0.5 s after its last line destroying the XLA
    client and its thread pools; every file we write is closed by then, so the script
    flushes its streams and leaves at once (`main` itself returns normally, for callers
    and tests that run it in process)."""
    rc = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(rc)


if __name__ == "__main__":
    entry()
