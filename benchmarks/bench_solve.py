"""Benchmark: one Newton solve with jaxbrach against "the scipy way".

What is compared
----------------
1. In-process solves of two published gaits from the same guesses:

   * two-link continuous contact, guess (1.55, 11.7), section at the first
     downward zero of theta1_dot;
   * five-link ricochet, release 22.3 deg, guess (13.7, -2.48, 7.93, -1.70, -5.64),
     section at the flight apex.

   jaxbrach: `jaxbrach.solve` (diffrax Dopri8 at rtol = atol = 1e-12, events
   located by Newton, optimistix Newton with forward-mode autodiff Jacobians, all
   jit-compiled).  The first call traces and compiles; warm calls are timed with
   `jax.block_until_ready` and the median of --repeats is reported.  "Compile" is the
   first call minus the warm median.  No persistent compilation cache is used here.

   The scipy way, written below in plain numpy: the closed-form equations of motion
   of docs/physics.md, "Equations of motion" (K = A^T diag(m) A, b = A^T m,
   M_jk = K_jk cos(th_j - th_k) + delta_jk I_j, f = -(K o sin(th_j - th_k)) thd^2 - g b o sin th;
   free flight with the shoulder as base), `scipy.integrate.solve_ivp(method="DOP853",
   rtol=atol=1e-12)` with terminal events, and `scipy.optimize.root(method="hybr")`
   (MINPACK, finite-difference Jacobian, Broyden updates) with xtol = 1e-12.  Lever
   matrices, masses, inertias and g are taken from the jaxbrach model, so both solve
   exactly the same problem.  The median of --repeats solves is reported.

   Both roots are compared (max |difference| of the rates) and both residuals are
   reported, plus the scipy residual evaluated at the jax root (an independent check
   of the jax dynamics, events and residuals).

2. Whole-process timings (skip with --skip-cli):

   * `jaxbrach solve five-link --gait ricochet --release 22.3 --guess ... --json`, run
     twice with JAXBRACH_CACHE_DIR set to a fresh temporary directory: cold cache,
     then warm cache;
   * this script's own scipy solve in a fresh process
     (`python benchmarks/bench_solve.py --scipy-only five-link --model-json FILE`),
     imports included.  The model parameters travel in a small JSON file so that the
     scipy process never imports jax.

Usage: python benchmarks/bench_solve.py [--json OUT] [--repeats N] [--skip-cli]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
from bench_process import print_startup_table, startup_rounds  # (beside this script)
from scipy_way import (  # noqa: F401  (re-exported: bench_search, bench_continue)
    ATOL,
    FAIL,
    RTOL,
    T_MAX,
    XTOL,
    NumpyChain,
    continuous_residual,
    integrate_to_event,
    ricochet_residual,
    scipy_residual,
    scipy_solve,
    terminal_event,
    wrap,
)

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "bench_solve.json"
TARGET_WARM_SPEEDUP = 10.0  # five-link: scipy solve / jax warm solve
TARGET_CLI_RATIO = 2.0  # warm-cache CLI process / scipy process
PROCESS_ROUNDS = 5  # fresh processes per start-up timing (bench_process.py)


@dataclasses.dataclass(frozen=True)
class Case:
    """One gait to solve: model, gait, guess of the mid-swing rates, release (deg)."""

    model: str
    gait: str
    guess: tuple[float, ...]
    release_deg: float | None = None

    @property
    def name(self) -> str:
        return f"{self.model} {self.gait}"


CASES = (
    Case("two-link", "continuous", (1.55, 11.7)),
    Case("five-link", "ricochet", (13.7, -2.48, 7.93, -1.70, -5.64), 22.3),
)
CLI_CASE = CASES[1]


def bench_scipy(chain: NumpyChain, case: Case, repeats: int) -> dict:
    runs = [scipy_solve(chain, case) for _ in range(repeats)]
    out = dict(runs[-1])
    del out["seconds"]
    times = [r["seconds"] for r in runs]
    out.update(solve_s_median=statistics.median(times), solve_s_all=times)
    return out


# ---------------------------------------------------------------- jaxbrach


def bench_jax(case: Case, repeats: int) -> tuple[dict, object]:
    """First (compiling) call and `repeats` warm calls of jaxbrach's solve."""
    import jax

    import jaxbrach as jb

    model = jb.get_model(case.model)

    def call():
        t0 = time.perf_counter()
        s = jb.solve(model, case.gait, list(case.guess), release_deg=case.release_deg)
        jax.block_until_ready(s.params)
        return s, time.perf_counter() - t0

    s, first = call()
    warm = [call()[1] for _ in range(repeats)]
    median = statistics.median(warm)
    params = np.asarray(s.params)
    out = {
        "first_call_s": first,
        "warm_s_median": median,
        "warm_s_all": warm,
        "compile_s": first - median,
        "rates": params[: model.n].tolist(),
        "release_rad": float(params[model.n]) if case.release_deg is not None else None,
        "converged": bool(s.converged),
        "result": s.result_name,
        "iterations": int(s.iterations),
        "residual_max": float(s.residual_max),
        "section_time": float(s.half.t_section),
    }
    return out, model


def bench_case(case: Case, repeats: int) -> dict:
    """jax and scipy on one gait, and how their roots compare."""
    jx, model = bench_jax(case, repeats)
    chain = NumpyChain.from_model(model)
    sp = bench_scipy(chain, case, repeats)
    res_at_jax, _ = scipy_residual(chain, case, jx["rates"])
    return {
        "case": case.name,
        "model": case.model,
        "gait": case.gait,
        "release_deg": case.release_deg,
        "guess": list(case.guess),
        "jax": jx,
        "scipy": sp,
        "ratio_scipy_over_jax": sp["solve_s_median"] / jx["warm_s_median"],
        "root_max_abs_diff": float(np.max(np.abs(np.subtract(jx["rates"], sp["rates"])))),
        "section_time_diff": abs(jx["section_time"] - sp["section_time"]),
        "scipy_residual_at_jax_root": float(np.max(np.abs(res_at_jax))),
    }


# ------------------------------------------------------------ whole process


def jaxbrach_command() -> list[str] | None:
    """The `jaxbrach` entry point of this interpreter's environment, else on PATH."""
    beside = Path(sys.executable).parent / "jaxbrach"
    if beside.exists():
        return [str(beside)]
    found = shutil.which("jaxbrach")
    return [found] if found else None


def timed_run(cmd: list[str], env: dict | None = None, timeout: float = 600.0) -> dict:
    """Run a command, return wall time, exit code, stderr tail and parsed JSON stdout."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return {"seconds": time.perf_counter() - t0, "rc": None, "error": str(exc)}
    out = {"seconds": time.perf_counter() - t0, "rc": p.returncode}
    try:
        out["json"] = json.loads(p.stdout)
    except json.JSONDecodeError:
        out["stdout_tail"] = p.stdout[-500:]
    if p.returncode != 0:
        out["stderr_tail"] = p.stderr[-1500:]
    return out


def cli_ok(run: dict) -> bool:
    return run.get("rc") in (0, 1) and isinstance(run.get("json"), dict)


def bench_processes(case: Case, chain: NumpyChain) -> dict:
    """Cold- and warm-cache `jaxbrach solve` processes against the scipy process."""
    out: dict = {"command": None, "notes": []}
    with tempfile.TemporaryDirectory(prefix="bench_solve_") as tmp:
        params_file = Path(tmp) / "model.json"
        params_file.write_text(json.dumps(chain.to_dict()))
        scipy_cmd = [sys.executable, str(Path(__file__).resolve()), "--scipy-only", case.model]
        scipy_run = timed_run(scipy_cmd + ["--model-json", str(params_file)])
        out["scipy_process"] = scipy_run
        if scipy_run.get("rc") != 0:
            out["notes"].append("the scipy-only subprocess failed")

        exe = jaxbrach_command()
        if exe is None:
            out["notes"].append("no `jaxbrach` executable found: CLI timings skipped")
            return out
        cmd = exe + ["solve", case.model, "--gait", case.gait]
        if case.release_deg is not None:
            cmd += ["--release", str(case.release_deg)]
        cmd += ["--guess", ",".join(str(r) for r in case.guess), "--json"]
        out["command"] = " ".join(cmd[1:])
        cache = Path(tmp) / "jax-cache"
        env = dict(os.environ, JAXBRACH_CACHE_DIR=str(cache))
        cold = timed_run(cmd, env)
        warm = timed_run(cmd, env)
        out.update(cli_cold=cold, cli_warm=warm)
        out["startup"] = startup_rounds(
            exe,
            cmd[1:],
            case.model,
            PROCESS_ROUNDS,
            timed_run,
            scipy_cmd + ["--model-json", str(params_file)],
        )
        out["cache_files"] = (
            sum(1 for p in cache.rglob("*") if p.is_file()) if cache.exists() else 0
        )
    if not (cli_ok(cold) and cli_ok(warm)):
        tail = (cold.get("stderr_tail") or cold.get("error") or "").strip().splitlines()
        last = tail[-1] if tail else "?"
        out["notes"].append(f"`jaxbrach solve` failed (rc={cold.get('rc')}): {last}")
        return out
    if out["cache_files"] == 0:
        out["notes"].append("JAXBRACH_CACHE_DIR stayed empty: the CLI did not use the cache")
    out["cli_rates"] = warm["json"].get("rates")
    if scipy_run.get("rc") == 0:
        out["ratio_warm_cli_over_scipy"] = warm["seconds"] / scipy_run["seconds"]
        sp_rates = scipy_run["json"]["rates"]
        if out["cli_rates"] is not None:
            diff = np.max(np.abs(np.subtract(out["cli_rates"], sp_rates)))
            out["cli_root_max_abs_diff_vs_scipy"] = float(diff)
    return out


# ----------------------------------------------------------------- reporting


def machine_info() -> dict:
    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    try:
        import jax

        info.update(jax=jax.__version__, jax_devices=[str(d) for d in jax.devices()])
    except Exception as exc:  # informational only
        info["jax"] = f"unavailable: {exc}"
    return info


def print_solve_table(rows: list[dict]) -> None:
    head = (
        f"{'gait':<22}{'jax compile s':>14}{'jax warm ms':>13}{'scipy ms':>11}"
        f"{'scipy/jax':>11}{'|d rates|':>11}{'jax res':>10}{'scipy res':>11}"
        f"{'jax it':>8}{'scipy nfev':>12}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        jx, sp = r["jax"], r["scipy"]
        print(
            f"{r['case']:<22}{jx['compile_s']:>14.2f}{1e3 * jx['warm_s_median']:>13.1f}"
            f"{1e3 * sp['solve_s_median']:>11.1f}{r['ratio_scipy_over_jax']:>11.1f}"
            f"{r['root_max_abs_diff']:>11.1e}{jx['residual_max']:>10.1e}"
            f"{sp['residual_max']:>11.1e}{jx['iterations']:>8d}{sp['nfev']:>12d}"
        )
    for r in rows:
        jx, sp = r["jax"], r["scipy"]
        print(
            f"  {r['case']}: jax {jx['result']!r}, scipy success={sp['success']} "
            f"({sp['message']}); scipy residual at the jax root "
            f"{r['scipy_residual_at_jax_root']:.1e}; section time diff "
            f"{r['section_time_diff']:.1e} s"
        )
    five = next((r for r in rows if r["model"] == "five-link"), None)
    if five is not None:
        ratio = five["ratio_scipy_over_jax"]
        verdict = "met" if ratio >= TARGET_WARM_SPEEDUP else "NOT met"
        print(
            f"  target five-link warm speed-up >= {TARGET_WARM_SPEEDUP:g}x: {ratio:.1f}x, {verdict}"
        )


def print_process_table(proc: dict) -> None:
    print()
    print(f"whole process, {CLI_CASE.name} (release {CLI_CASE.release_deg} deg)")
    sp = proc.get("scipy_process", {})
    if sp.get("rc") == 0:
        print(f"  scipy process            {sp['seconds']:8.2f} s")
    for key, label in (
        ("cli_cold", "jaxbrach CLI, cold cache"),
        ("cli_warm", "jaxbrach CLI, warm cache"),
    ):
        run = proc.get(key)
        if run is not None and cli_ok(run):
            print(f"  {label:<24} {run['seconds']:8.2f} s  (rc {run['rc']})")
    if "ratio_warm_cli_over_scipy" in proc:
        ratio = proc["ratio_warm_cli_over_scipy"]
        verdict = "met" if ratio <= TARGET_CLI_RATIO else "NOT met"
        print(
            f"  warm-cache CLI / scipy process: {ratio:.2f} "
            f"(target <= {TARGET_CLI_RATIO:g}: {verdict})"
        )
    if "cli_root_max_abs_diff_vs_scipy" in proc:
        print(
            f"  CLI root vs scipy root: max |d rates| {proc['cli_root_max_abs_diff_vs_scipy']:.1e}"
        )
    for note in proc.get("notes", []):
        print(f"  note: {note}")
    if "startup" in proc:
        print_startup_table(proc["startup"])


# ----------------------------------------------------------------------- main


def scipy_only(model_name: str, model_json: str | None) -> int:
    """Solve one case the scipy way and print its result as JSON (for process timing)."""
    case = next(c for c in CASES if c.model == model_name)
    if model_json:
        chain = NumpyChain.from_dict(json.loads(Path(model_json).read_text()))
    else:  # parameters from jaxbrach: this imports jax as well
        import jaxbrach as jb

        chain = NumpyChain.from_model(jb.get_model(model_name))
    out = scipy_solve(chain, case)
    print(json.dumps(out))
    return 0 if out["success"] else 1


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=str(DEFAULT_JSON), help="output JSON (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=5, help="timed warm repeats (default 5)")
    p.add_argument("--skip-cli", action="store_true", help="skip the whole-process timings")
    p.add_argument(
        "--scipy-only",
        choices=sorted({c.model for c in CASES}),
        help="internal: run only the scipy solve of that model's case and print JSON",
    )
    p.add_argument("--model-json", help="internal: model parameters for --scipy-only")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.scipy_only:
        return scipy_only(args.scipy_only, args.model_json)

    rows = [bench_case(case, args.repeats) for case in CASES]
    report: dict = {
        "machine": machine_info(),
        "repeats": args.repeats,
        "settings": {"rtol": RTOL, "atol": ATOL, "scipy_xtol": XTOL, "t_max": T_MAX},
        "targets": {
            "five_link_warm_speedup_min": TARGET_WARM_SPEEDUP,
            "warm_cli_over_scipy_process_max": TARGET_CLI_RATIO,
        },
        "solves": rows,
    }
    print_solve_table(rows)
    if args.skip_cli:
        report["processes"] = {"skipped": True}
    else:
        import jaxbrach as jb

        chain = NumpyChain.from_model(jb.get_model(CLI_CASE.model))
        report["processes"] = bench_processes(CLI_CASE, chain)
        print_process_table(report["processes"])

    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
