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
from .common import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    BadInput,
    Parser,
    check_input_paths,
    check_output_paths,
)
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
        check_input_paths(args)
        if getattr(args, "uses_jax", True):  # `params` is a lookup: no jax imported
            from ..infra.cache import enable_compilation_cache

            enable_compilation_cache()
        func = args.func
        if getattr(args, "distributed", False):  # joins its cluster before any JAX computation
            from .cluster_jobs import DISTRIBUTED

            func = DISTRIBUTED[args.command]
        return func(args)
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
