"""Whole-process start-up timings for bench_solve.py (issue 14 item 6): `jaxbrach solve`
with a cold and a warm compilation cache, `jaxbrach --help` and `jaxbrach params MODEL`,
each in fresh processes, alternating round by round with the scipy script's process, reported
as medians.

The processes run without PYTHONDONTWRITEBYTECODE (set in some sandboxes and containers):
Python then imports from compiled bytecode as it does in a user's installation, not
compiling every module of jaxbrach (and of an editable install) from source each time,
which cost 0.4-0.7 s a process on the 2-core machine (22 December)."""

from __future__ import annotations

import os
import statistics
import tempfile
from collections.abc import Callable
from pathlib import Path

TARGETS_S = {"solve_warm": 2.0, "help": 0.5, "params": 0.5}  # whole process, seconds
LABELS = {
    "solve_cold": "jaxbrach solve, cold cache",
    "solve_warm": "jaxbrach solve, warm cache",
    "help": "jaxbrach --help",
    "params": "jaxbrach params MODEL",
    "scipy": "scipy script (the same solve)",
}


def startup_rounds(
    exe: list[str],
    solve_args: list[str],
    model: str,
    rounds: int,
    run: Callable,
    scipy_cmd: list[str] | None = None,
):
    """`rounds` rounds of the processes (alternating); `run(cmd, env)` times one.

    Cold: a fresh empty cache directory each round.  Warm: one directory filled by a first
    (untimed) solve.  `scipy_cmd`, if given, is timed in every round too.  Returns
    {"runs": {label: [run...]}, "median_s": {label: s}}.
    """
    runs: dict[str, list[dict]] = {k: [] for k in LABELS}
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        warm_env = dict(base, JAXBRACH_CACHE_DIR=str(Path(tmp) / "warm"))
        run(exe + solve_args, warm_env)  # fills the warm cache (untimed)
        for r in range(rounds):
            if scipy_cmd is not None:
                runs["scipy"].append(run(scipy_cmd, base))
            cold_env = dict(base, JAXBRACH_CACHE_DIR=str(Path(tmp) / f"cold{r}"))
            runs["solve_cold"].append(run(exe + solve_args, cold_env))
            runs["solve_warm"].append(run(exe + solve_args, warm_env))
            runs["help"].append(run(exe + ["--help"], warm_env))
            runs["params"].append(run(exe + ["params", model], warm_env))
    medians = {k: statistics.median(x["seconds"] for x in v) for k, v in runs.items() if v}
    return {"rounds": rounds, "runs": runs, "median_s": medians}


def print_startup_table(startup: dict) -> None:
    """The README table: medians, the targets and whether they are met."""
    print(f"\nwhole-process start-up, medians of {startup['rounds']} fresh processes each")
    print(f"  {'process':<28}{'median s':>9}{'target':>9}  met")
    for key, label in LABELS.items():
        if key not in startup["median_s"]:
            continue
        s = startup["median_s"][key]
        target = TARGETS_S.get(key)
        tgt = f"<= {target:g}" if target else "-"
        met = ("yes" if s <= target else "NO") if target else ""
        print(f"  {label:<28}{s:>9.2f}{tgt:>9}  {met}")
    med = startup["median_s"]
    if "scipy" in med and "solve_warm" in med:
        print(f"  warm solve / scipy script: {med['solve_warm'] / med['scipy']:.2f}")
