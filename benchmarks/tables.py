"""The tables of docs/benchmarks.md, generated from the JSON the benchmark scripts write.

    python benchmarks/tables.py --update docs/benchmarks.md benchmarks/bench_solve.json ...
    python benchmarks/tables.py --check docs/benchmarks.md benchmarks/bench_solve.json ...
    python benchmarks/tables.py benchmarks/bench_solve.json      # print the tables

Without FILEs, the scripts' default outputs that exist are read: benchmarks/bench_solve.json,
bench_search.json, bench_continue.json, bench_distributed.json,
bench_distributed_simulate.json, bench_compile.json, bench_simulate.json, and
asymmetric_search.json in the current folder (`benchmarks/study.py` writes only with
`--json FILE`: name it).

Each table sits on the page between `<!-- bench:NAME -->` and `<!-- /bench:NAME -->`.  Which
script wrote a file is read from its keys (`kind`), and each script's file fills its own
tables (`TABLES`): bench_solve.py `solve` and `process` (the whole-process start-up
timings of bench_process.py), bench_search.py `search`, `search-scipy` and
`search-devices`, bench_continue.py `continue`, bench_distributed.py `distributed` (or,
with --simulate, `distributed-simulate`), study.py `study`, asymmetric_search.py
`asymmetric`, bench_compile.py `compile`, bench_simulate.py `simulate`.  A table whose
part of the run is not in the file (bench_solve.py --skip-cli, bench_search.py
--skip-processes) is left as it is.

The first line of each table says where and when: the machine from the file's `machine`
(its `description`, or its cores, accelerators, system and jax version) and the date from
its `date` (YYYY-MM-DD), or the file's modification date where it has none (the scripts
write no date).  `--update` rewrites the tables; `--check` rewrites nothing and exits 1
when a table on the page differs from what the files give (a diff says where).
"""

from __future__ import annotations

import argparse
import datetime
import difflib
import json
import math
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_process import TARGETS_S  # noqa: E402  (stdlib only: no jax, no scipy)

DASH = "—"
DEFAULT_FILES = (
    HERE / "bench_solve.json",
    HERE / "bench_search.json",
    HERE / "bench_continue.json",
    HERE / "bench_distributed.json",
    HERE / "bench_distributed_simulate.json",
    Path("asymmetric_search.json"),
    HERE / "bench_compile.json",
    HERE / "bench_simulate.json",
)


# ------------------------------------------------------------------ formatting


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def num(x, spec: str = ".2f", scale: float = 1.0) -> str:
    """`x * scale` formatted by `spec`; a dash where it is missing or not finite."""
    if not _finite(x):
        return DASH
    return format(x * scale if scale != 1 else x, spec)


def tol(x) -> str:
    """A tolerance as `1e-7` (not `1e-07`)."""
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", format(x, "g")) if _finite(x) else DASH


def ratio(a, b):
    """a / b, or None where either is missing, not finite, or b is not positive."""
    return a / b if _finite(a) and _finite(b) and b > 0 else None


def times(x) -> str:
    """A ratio as `12.3×`: two decimals below 10, one below 100, none above."""
    if not _finite(x):
        return DASH
    return f"{x:.2f}×" if x < 10 else f"{x:.1f}×" if x < 100 else f"{x:.0f}×"


def yes(x) -> str:
    return DASH if x is None else ("yes" if x else "**no**")


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table: the header, the rule, one line per row."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def machine(doc: dict) -> str:
    """Where it ran, in words, from the file's `machine` object."""
    m = doc.get("machine")
    if isinstance(m, str):
        return m
    if not isinstance(m, dict) or not m:
        return "a machine the file does not describe"
    if m.get("description"):
        return str(m["description"])
    cores = m.get("cores") or m.get("cpu_count")
    what = f"a {cores}-core CPU" if cores else "a CPU"
    accel = [str(d) for d in m.get("jax_devices") or [] if not str(d).lower().startswith("cpu")]
    if accel:
        what = f"{len(accel)} accelerator{'s' if len(accel) > 1 else ''} ({accel[0]}) and {what}"
    extra = [str(m["platform"]).split("-")[0]] if m.get("platform") else []
    extra += [f"jax {m['jax']}"] if m.get("jax") else []
    return what + (f" ({', '.join(extra)})" if extra else "")


def stamp(doc: dict, date: str, command: str) -> str:
    """The table's first line: when, where, and the command that measured it."""
    return f"*Measured {date} on {machine(doc)}: `{command}`.*"


def file_date(doc: dict, path: Path | None) -> str:
    """The file's `date`, else its modification date (YYYY-MM-DD)."""
    if doc.get("date"):
        return str(doc["date"])
    if path is not None and path.exists():
        return datetime.date.fromtimestamp(path.stat().st_mtime).isoformat()
    return "date not recorded"


# ------------------------------------------------------------------ bench_solve.py


def render_solve(doc: dict, date: str) -> str | None:
    solves = doc.get("solves")
    if not solves:
        return None
    st = doc.get("settings", {})
    head = [
        "gait",
        "jaxbrach warm (ms)",
        "scipy (ms)",
        "scipy / jaxbrach",
        "first call (s)",
        "compile (s)",
        "Newton steps",
        "scipy evaluations",
        "max \\|Δ rates\\|",
    ]
    rows = []
    for r in solves:
        jx, sp = r.get("jax", {}), r.get("scipy", {})
        warm, slow = jx.get("warm_s_median"), sp.get("solve_s_median")
        rows.append(
            [
                r.get("case", DASH),
                num(warm, ".1f", 1e3),
                num(slow, ".1f", 1e3),
                times(ratio(slow, warm) or r.get("ratio_scipy_over_jax")),
                num(jx.get("first_call_s"), ".1f"),
                num(jx.get("compile_s"), ".1f"),
                num(jx.get("iterations"), "d"),
                num(sp.get("nfev"), "d"),
                num(r.get("root_max_abs_diff"), ".1e"),
            ]
        )
    intro = (
        f"In one process: warm solves, medians of {doc.get('repeats', DASH)}; compile = the "
        f"first call minus the warm median; both integrate at rtol = atol = "
        f"{tol(st.get('rtol'))}."
    )
    return "\n".join(
        [stamp(doc, date, "python benchmarks/bench_solve.py"), "", intro, ""] + table(head, rows)
    )


PROCESS_ROWS = {
    "solve_warm": "`jaxbrach solve`, warm cache",
    "solve_cold": "`jaxbrach solve`, cold cache",
    "help": "`jaxbrach --help`",
    "params": "`jaxbrach params MODEL`",
    "scipy": "the scipy script (the same solve, imports included)",
}


def render_process(doc: dict, date: str) -> str | None:
    proc = doc.get("processes") or {}
    startup = proc.get("startup")
    if not startup or not startup.get("median_s"):
        return None
    med = startup["median_s"]
    rows = []
    for key, label in PROCESS_ROWS.items():
        if key not in med:
            continue
        target = TARGETS_S.get(key)
        met = (yes(med[key] <= target) if _finite(med[key]) else DASH) if target else ""
        rows.append([label, num(med[key], ".2f"), f"≤ {target:g}" if target else "", met])
    command = proc.get("command") or "solve ..."
    intro = (
        f"Whole processes (`{command}`), medians of {startup.get('rounds', DASH)} rounds of "
        f"fresh processes, alternating; cold: an empty compilation cache each round.  Warm "
        f"solve / scipy script: {num(ratio(med.get('solve_warm'), med.get('scipy')), '.2f')}."
    )
    lines = [stamp(doc, date, "python benchmarks/bench_solve.py"), "", intro, ""]
    return "\n".join(lines + table(["process", "median (s)", "target (s)", "met"], rows))


# ------------------------------------------------------------------ bench_search.py


def _layout(devices, workers) -> str:
    """`2 × 1` (devices × worker threads); a dash where neither is known."""
    if devices is None and workers is None:
        return DASH
    return f"{DASH if devices is None else devices} × {DASH if workers is None else workers}"


def _search_command(doc: dict) -> str:
    big = (doc.get("args") or {}).get("big")
    return "python benchmarks/bench_search.py" + (" --big" if big else "")


def render_search(doc: dict, date: str) -> str | None:
    runs = doc.get("search")
    if not runs:
        return None
    head = [
        "model",
        "N",
        "devices × workers",
        "compile (s)",
        "after compile (ms/guess)",
        "roots/s",
        "converged",
        "distinct",
        "polish (s)",
        "search (s)",
        "peak RSS (MiB)",
    ]
    rows = [
        [
            r.get("model", DASH),
            num(r.get("n"), "d"),
            _layout(r.get("devices"), r.get("workers")),
            num(r.get("batch_compile_s"), ".2f"),
            num(r.get("ms_per_guess_warm"), ".2f"),
            num(r.get("roots_per_s"), ".0f"),
            num(r.get("n_converged"), "d"),
            num(r.get("n_distinct"), "d"),
            num(r.get("polish_s"), ".2f"),
            num(r.get("search_s"), ".2f"),
            num(r.get("peak_rss_mib"), ".0f"),
        ]
        for r in runs
    ]
    intro = (
        "In one process, one search after another (`jaxbrach.search`: the batched Newton, "
        "then dedup, polish, verification and classification); two-link continuous on the "
        "energy × phase grid, five-link ricochet at 22.3° on a box of rates around the "
        "published gait.  Compile: trace and compile before the first chunk (0 once the "
        "program is compiled)."
    )
    lines = [stamp(doc, date, _search_command(doc)), "", intro, ""] + table(head, rows)
    second = doc.get("second_call")
    if second:
        what = "recompiled" if second.get("recompiled") else "reused its compiled program"
        lines += [
            "",
            f"A second `batch_newton` call on the N = {second.get('n', DASH)} grid {what} "
            f"(compile {num(second.get('batch_compile_s'), '.2f')} s).",
        ]
    return "\n".join(lines)


def render_search_scipy(doc: dict, date: str) -> str | None:
    sp = doc.get("scipy")
    if not sp:
        return None
    mean = sp.get("s_per_guess_mean")
    st = sp.get("settings", {})
    rows = []
    cli = doc.get("cli") or {}
    for key in ("cold", "warm"):
        run = cli.get(key)
        if not run or "error" in run:
            continue
        n = cli.get("n")
        scipy_s = mean * n if _finite(mean) and _finite(n) else None
        rows.append(
            [
                f"`jaxbrach search`, {key} cache (median of {cli.get('repeats', DASH)})",
                num(n, "d"),
                num(run.get("wall_s"), ".1f"),
                num(scipy_s, ".0f"),
                times(ratio(scipy_s, run.get("wall_s")) or run.get("ratio")),
            ]
        )
    for r in doc.get("ratios") or []:
        if _finite(r.get("jax_process_s")) or _finite(r.get("ratio_process")):
            rows.append(
                [
                    "a fresh process, no cache",
                    num(r.get("n"), "d"),
                    num(r.get("jax_process_s"), ".1f"),
                    num(r.get("scipy_s"), ".0f"),
                    times(
                        ratio(r.get("scipy_s"), r.get("jax_process_s")) or r.get("ratio_process")
                    ),
                ]
            )
    for r in doc.get("ratios") or []:
        if _finite(r.get("jax_in_process_s")) or _finite(r.get("ratio_in_process")):
            rows.append(
                [
                    "in the benchmark's process (compiled)",
                    num(r.get("n"), "d"),
                    num(r.get("jax_in_process_s"), ".1f"),
                    num(r.get("scipy_s"), ".0f"),
                    times(
                        ratio(r.get("scipy_s"), r.get("jax_in_process_s"))
                        or r.get("ratio_in_process")
                    ),
                ]
            )
    intro = (
        f"The scipy way ({st.get('method', 'DOP853 + scipy.optimize.root(hybr)')}, rtol = atol "
        f"= {tol(st.get('rtol'))}, one core) on {sp.get('sample', DASH)} random guesses of "
        f"the two-link N = {sp.get('grid_n', DASH)} grid: {num(mean, '.1f', 1e3)} ms per guess; "
        f"{sp.get('n_converged_scipy', DASH)} converged, "
        f"{sp.get('n_scipy_roots_in_jax_solutions', DASH)} of them among the search's distinct "
        "gaits.  Its time per guess × N against jaxbrach's whole search, compilation included:"
    )
    head = ["jaxbrach", "N", "jaxbrach (s)", "scipy, extrapolated (s)", "scipy / jaxbrach"]
    lines = [stamp(doc, date, _search_command(doc)), "", intro, ""] + table(head, rows)
    return "\n".join(lines)


def render_search_devices(doc: dict, date: str) -> str | None:
    devices = doc.get("devices")
    if not devices:
        return None
    head = [
        "N",
        "devices × workers",
        "process (s)",
        "search (s)",
        "after compile (ms/guess)",
        "speed-up, process",
        "speed-up, batch after compile",
        "same results",
    ]
    rows = []
    for dev in devices:
        runs = dev.get("runs") or []
        base = runs[0] if runs else {}
        for k, run in enumerate(runs):
            if "error" in run:
                rows.append([num(dev.get("n"), "d"), "failed", *[DASH] * 6])
                continue
            same = None
            if k:
                key = "two_devices" if k == 1 else "default"
                checks = (dev.get(key) or {}).get("same_results")
                if checks:
                    same = bool(checks.get("same_codes")) and bool(
                        checks.get("same_distinct_solutions")
                    )
            rows.append(
                [
                    num(dev.get("n"), "d"),
                    _layout(run.get("jax_devices"), run.get("workers")),
                    num(run.get("wall_s"), ".1f"),
                    num(run.get("search_s"), ".1f"),
                    num(run.get("ms_per_guess_warm"), ".2f"),
                    times(ratio(base.get("wall_s"), run.get("wall_s"))) if k else "1 (base)",
                    times(ratio(base.get("batch_run_s"), run.get("batch_run_s"))) if k else "",
                    yes(same) if k else "",
                ]
            )
    intro = (
        "The two-link search in fresh processes (no cache): one core (1 device × 1 worker, "
        "the base), two host devices (`--xla_force_host_platform_device_count=2`, one "
        "`shard_map` program) and the default (1 CPU device, a worker per core)."
    )
    lines = [stamp(doc, date, _search_command(doc)), "", intro, ""] + table(head, rows)
    return "\n".join(lines)


# ------------------------------------------------------------------ bench_continue.py


def render_continue(doc: dict, date: str) -> str | None:
    fam, sp = doc.get("family"), doc.get("scipy_family") or {}
    if not fam:
        return None
    steps = num(sp.get("steps"), "d")
    if _finite(sp.get("converged")):
        steps += f" ({sp['converged']} converged)"
    compiles = (
        f"{num(fam.get('xla_compiles_first_run'), 'd')} / "
        f"{num(fam.get('xla_compiles_warm_run'), 'd')}"
    )
    rows = [
        ["steps (corrector calls)", num(fam.get("corrector_calls"), "d"), steps],
        [
            "ms per step, after compile",
            num(fam.get("ms_per_call"), ".1f"),
            num(sp.get("ms_per_step"), ".1f"),
        ],
        ["first run, compile included (s)", num(fam.get("first_run_s"), ".1f"), ""],
        ["XLA compiles, first / warm run", compiles, ""],
        [
            "scipy / jaxbrach per step",
            "",
            times(ratio(sp.get("ms_per_step"), fam.get("ms_per_call")) or doc.get("ratio")),
        ],
    ]
    points = f" ({fam['points']} points)" if _finite(fam.get("points")) else ""
    intro = (
        "The three-link ricochet family in the release angle, 20° → 25°, from the published "
        f"gait{points}; scipy: natural-parameter steps over the same release angles, "
        "`root(hybr)` from the previous root."
    )
    lines = [stamp(doc, date, "python benchmarks/bench_continue.py"), "", intro, ""]
    lines += table(["", "jaxbrach", "scipy"], rows)
    cli = doc.get("cli")
    if cli:
        hrows = []
        for name, label in (
            ("three->five", "three-link → five-link"),
            ("two->three", "two-link → three-link"),
        ):
            cold, warm = cli.get(f"{name} cold") or {}, cli.get(f"{name} warm") or {}
            if cold or warm:
                hrows.append(
                    [
                        f"`jaxbrach homotopy`, {label}",
                        num(cold.get("seconds"), ".1f"),
                        num(warm.get("seconds"), ".1f"),
                        num(warm.get("points", cold.get("points")), "d"),
                    ]
                )
        lines += [""] + table(["command", "cold cache (s)", "warm cache (s)", "points"], hrows)
    return "\n".join(lines)


# ------------------------------------------------------------------ bench_distributed.py


def render_distributed(doc: dict, date: str) -> str | None:
    rows_in = doc.get("rows")
    if not rows_in:
        return None
    head = [
        "N",
        "1 process (s)",
        "2 processes (s)",
        "speed-up",
        "target",
        "search stage 1 / 2 (s)",
        "distinct gaits",
        "same results",
    ]
    rows, repeats = [], DASH
    for r in rows_in:
        repeats = r.get("repeats", repeats)
        if "error" in r:
            rows.append([num(r.get("n"), "d"), "failed", *[DASH] * 6])
            continue
        same = r.get("same")
        rows.append(
            [
                num(r.get("n"), "d"),
                num(r.get("one_wall_s"), ".1f"),
                num(r.get("two_wall_s"), ".1f"),
                times(ratio(r.get("one_wall_s"), r.get("two_wall_s")) or r.get("speedup")),
                f"≥ {r['target']:g}×" if _finite(r.get("target")) else DASH,
                f"{num(r.get('one_search_s'), '.1f')} / {num(r.get('two_search_s'), '.1f')}",
                num(r.get("n_distinct"), "d"),
                yes(all(same.values()) if same else None),
            ]
        )
    intro = (
        "The whole `jaxbrach search two-link --gait continuous --grid N` command in fresh "
        f"processes, 1 worker each, compilation cache off; medians of {repeats}, 1 and 2 "
        "processes interleaved (2: `benchmarks/launch_local.py -n 2`).  Same results: the "
        "codes per result name, the converged count and the distinct gaits."
    )
    cmd = f"python benchmarks/bench_distributed.py --repeats {repeats}"
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


def render_distributed_simulate(doc: dict, date: str) -> str | None:
    rows_in = doc.get("rows")
    if not rows_in:
        return None
    head = [
        "grid",
        "strides",
        "1 process (s)",
        "2 processes (s)",
        "speed-up",
        "CPU 1 / 2 (s)",
        "same map",
    ]
    rows = []
    for r in rows_in:
        if "error" in r:
            rows.append([r.get("grid", DASH), "failed", *[DASH] * 5])
            continue
        rows.append(
            [
                r.get("grid", DASH),
                num(r.get("strides"), "d"),
                num(r.get("one_wall_s"), ".1f"),
                num(r.get("two_wall_s"), ".1f"),
                times(ratio(r.get("one_wall_s"), r.get("two_wall_s")) or r.get("speedup")),
                f"{num(r.get('one_cpu_s'), '.0f')} / {num(r.get('two_cpu_s'), '.0f')}",
                yes(r.get("same_map")),
            ]
        )
    intro = (
        "`jaxbrach simulate` of the two-link gait over a grid of perturbed starts in fresh "
        "processes (cache off): 1 process against 2; CPU: user + system seconds of all "
        "processes of a run."
    )
    cmd = "python benchmarks/bench_distributed.py --simulate"
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


# ------------------------------------------------------------------ bench_simulate.py


def render_simulate(doc: dict, date: str) -> str | None:
    rows_in = doc.get("rows")
    if not rows_in:
        return None
    head = ["gait", "points", "strategy", "first call (s)", "warm (s)", "ms a point", "vmap / map"]
    head += ["same outcomes", "max energy-end difference (J)"]
    rows = []
    for r in rows_in:
        for s in ("map", "vmap"):
            x = r.get(s) or {}
            last = s == "vmap"
            rows.append(
                [
                    r.get("gait", DASH) if not last else "",
                    num(r.get("points"), "d") if not last else "",
                    s,
                    num(x.get("first_s"), ".2f"),
                    num(x.get("warm_s"), ".2f"),
                    num(x.get("ms_per_point"), ".1f"),
                    times(r.get("vmap_over_map")) if last else "",
                    yes(r.get("same_outcomes")) if last else "",
                    num(r.get("max_energy_end_diff"), ".1e") if last else "",
                ]
            )
    intro = (
        f"`jb.simulate_grid` over one batch of a K x K grid, {doc.get('strides', DASH)} "
        "strides, with each strategy in one process: the first call (for vmap, its "
        "compile into an empty cache; the one-stride program that map runs is built "
        f"before, as every `simulate` builds it); warm: the median of "
        f"{doc.get('repeats', DASH)} calls."
    )
    cmd = "python benchmarks/bench_simulate.py"
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


# ------------------------------------------------------------------ study.py


def render_study(doc: dict, date: str) -> str | None:
    seeds, outcome = doc.get("seeds"), doc.get("outcome")
    if not seeds or outcome is None:
        return None
    axes = doc.get("axes") or []
    ny, nx = len(outcome), len(outcome[0]) if outcome else 0
    total = nx * ny
    rows = []
    for seed in seeds:
        pts = seed.get("points") or []
        found = sum(p.get("rates") is not None for p in pts)
        gibbon = sum(bool(p.get("gibbon_like")) and p.get("rates") is not None for p in pts)
        rows.append([seed.get("label", DASH), found, gibbon, found - gibbon, total - found])
    flat = [o for row in outcome for o in row]
    best = [sum(o == k for o in flat) for k in range(3)]
    rows.append(["the best of the seeds", best[0] + best[1], best[0], best[1], best[2]])
    sec = doc.get("seconds") or {}
    ranges = ", ".join(
        f"{a['name']} {min(a['values']):.3g}–{max(a['values']):.3g}"
        for a in axes
        if a.get("values")
    )
    intro = (
        f"The {doc.get('model', DASH)} model over {nx} × {ny} points ({ranges}): at how many "
        "points each seed's family gives a gait, and whether it is gibbon-like."
    )
    if any(_finite(sec.get(k)) for k in ("solve", "judge", "total")):
        intro += (
            f"  Solve {num(sec.get('solve'), '.1f')} s, judge {num(sec.get('judge'), '.1f')} s, "
            f"total {num(sec.get('total'), '.1f')} s; {doc.get('row_calls', DASH)} row calls."
        )
    head = ["seed", "gait found", "gibbon-like", "not gibbon-like", "no gait found"]
    cmd = f"python benchmarks/study.py --n {nx} --json FILE"
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


# ------------------------------------------------------------------ asymmetric_search.py

ASYM_COLUMNS = (
    "guesses",
    "converged",
    "distinct",
    "symmetric",
    "asymmetric",
    "verified",
    "degenerate",
)


def render_asymmetric(doc: dict, date: str) -> str | None:
    searches = doc.get("searches")
    if not searches:
        return None
    rows = []
    guesses = DASH
    for name, out in searches.items():
        t = out.get("table") or {}
        guesses = t.get("guesses", guesses)
        rows.append(
            [name, *(num(t.get(c), "d") for c in ASYM_COLUMNS), num(out.get("elapsed_s"), ".0f")]
        )
    intro = (
        "Whole-stride shooting of the three-link model with no symmetry assumed: half the "
        "guesses random, half around the symmetric gaits; distinct roots tested for symmetry "
        "and verified on the stride map."
    )
    if _finite(doc.get("elapsed_s")):
        intro += f"  Total {doc['elapsed_s']:.0f} s."
    head = ["search", *ASYM_COLUMNS, "time (s)"]
    cmd = f"python benchmarks/asymmetric_search.py --guesses {guesses}"
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


# ------------------------------------------------------------------ bench_compile.py

COMPILE_PROGRAMS = {
    "solve": "Newton solve",
    "family": "family Jacobian",
    "stride-map": "stride map",
    "search": "search chunk",
    "corrector": "continuation step",
}


def render_compile(doc: dict, date: str) -> str | None:
    rows_in = doc.get("rows")
    if not rows_in:
        return None
    head = [
        "model",
        "program",
        "command",
        "HLO instructions",
        "StableHLO ops",
        "trace (s)",
        "lower (s)",
        "XLA compile (s)",
        "warm run (ms)",
    ]
    rows = []
    for r in rows_in:
        name = COMPILE_PROGRAMS.get(r.get("program"), r.get("program", DASH))
        command = f"`{r['command']}`" if r.get("command") else DASH
        if "error" in r:
            rows.append([r.get("model", DASH), name, command, "failed", *[DASH] * 5])
            continue
        rows.append(
            [
                r.get("model", DASH),
                name,
                command,
                num(r.get("hlo_instructions"), "d"),
                num(r.get("stablehlo_ops"), "d"),
                num(r.get("trace_s"), ".2f"),
                num(r.get("lower_s"), ".2f"),
                num(r.get("compile_s"), ".2f"),
                num(r.get("run_ms"), ".1f"),
            ]
        )
    intro = (
        "Each program a command compiles, traced, lowered and compiled in one process with "
        "jaxbrach's XLA options, nothing from a cache (stored programs and the compilation "
        "cache off); HLO instructions of the compiled module, StableHLO ops of the lowered "
        f"one; warm run: the median of {doc.get('repeats', DASH)} calls."
    )
    cmd = "python benchmarks/bench_compile.py"
    models = list(dict.fromkeys(r.get("model") for r in rows_in if r.get("model")))
    if set(models) != {"two-link", "five-link"}:
        cmd += " --models " + " ".join(models)
    programs = list(dict.fromkeys(r.get("program") for r in rows_in if r.get("program")))
    if set(programs) != set(COMPILE_PROGRAMS):
        cmd += " --programs " + " ".join(programs)
    return "\n".join([stamp(doc, date, cmd), "", intro, ""] + table(head, rows))


# ------------------------------------------------------------------ files and the page

TABLES = {
    "solve": (("solve", render_solve), ("process", render_process)),
    "search": (
        ("search", render_search),
        ("search-scipy", render_search_scipy),
        ("search-devices", render_search_devices),
    ),
    "continue": (("continue", render_continue),),
    "distributed": (("distributed", render_distributed),),
    "distributed-simulate": (("distributed-simulate", render_distributed_simulate),),
    "study": (("study", render_study),),
    "asymmetric": (("asymmetric", render_asymmetric),),
    "compile": (("compile", render_compile),),
    "simulate": (("simulate", render_simulate),),
}


def kind(doc: dict) -> str:
    """Which script wrote `doc` (a key of TABLES), from its keys."""
    if doc.get("kind") == "compile":
        return "compile"
    if "solves" in doc:
        return "solve"
    if doc.get("benchmark") == "bench_distributed":
        return "distributed"
    if doc.get("benchmark") == "bench_distributed --simulate":
        return "distributed-simulate"
    if doc.get("benchmark") == "bench_simulate":
        return "simulate"
    if "family" in doc and "scipy_family" in doc:
        return "continue"
    if isinstance(doc.get("search"), list):
        return "search"
    if "searches" in doc:
        return "asymmetric"
    if "axes" in doc and "seeds" in doc and "outcome" in doc:
        return "study"
    raise ValueError("not the JSON of a benchmark script (keys: " + ", ".join(doc) + ")")


def render(doc: dict, date: str) -> dict[str, str]:
    """{table name: its Markdown} for every table `doc` has the data for."""
    out = {}
    for name, fn in TABLES[kind(doc)]:
        text = fn(doc, date)
        if text is not None:
            out[name] = text
    return out


def render_files(paths: list[Path]) -> dict[str, str]:
    out: dict[str, str] = {}
    for path in paths:
        doc = json.loads(path.read_text())
        out.update(render(doc, file_date(doc, path)))
    return out


def _marker(name: str) -> re.Pattern:
    n = re.escape(name)
    return re.compile(rf"(<!-- bench:{n} -->\n)(.*?)(<!-- /bench:{n} -->)", re.DOTALL)


def current(page: str, name: str) -> str | None:
    """The text between a table's markers, or None where the page has no such markers."""
    m = _marker(name).search(page)
    return None if m is None else m.group(2)


def update(page: str, tables: dict[str, str]) -> str:
    """The page with each table's text between its markers (which must be there)."""
    for name, text in tables.items():
        pattern = _marker(name)
        if pattern.search(page) is None:
            raise KeyError(f"no <!-- bench:{name} --> ... <!-- /bench:{name} --> on the page")
        page = pattern.sub(lambda m, t=text: m.group(1) + t + "\n" + m.group(3), page, count=1)
    return page


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--update", metavar="PAGE", help="rewrite the tables on PAGE")
    mode.add_argument("--check", metavar="PAGE", help="exit 1 if PAGE's tables differ")
    ap.add_argument("files", nargs="*", type=Path, help="benchmark JSON files")
    args = ap.parse_args(argv)
    files = args.files or [p for p in DEFAULT_FILES if p.exists()]
    if not files:
        ap.error("no benchmark JSON given, and none of the scripts' default outputs exists")
    try:
        tables = render_files(files)
    except (OSError, ValueError) as exc:
        print(f"tables.py: {exc}", file=sys.stderr)
        return 2
    if not (args.update or args.check):
        for name, text in tables.items():
            print(f"<!-- bench:{name} -->\n{text}\n<!-- /bench:{name} -->\n")
        return 0
    page_path = Path(args.update or args.check)
    page = page_path.read_text(encoding="utf-8")
    try:
        new = update(page, tables)
    except KeyError as exc:
        print(f"tables.py: {page_path}: {exc.args[0]}", file=sys.stderr)
        return 2
    if args.update:
        if new != page:
            page_path.write_text(new, encoding="utf-8")
        print(f"{page_path}: {', '.join(tables)} ({'updated' if new != page else 'unchanged'})")
        return 0
    if new == page:
        print(f"{page_path}: {', '.join(tables)} as the JSON gives them")
        return 0
    sys.stdout.writelines(
        difflib.unified_diff(
            page.splitlines(keepends=True),
            new.splitlines(keepends=True),
            f"{page_path} (on the page)",
            f"{page_path} (from the JSON)",
        )
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
