"""Benchmark: the size and compile cost of each program a jaxbrach command compiles.

For the two-link continuous gait (guess 1.55, 11.7) and the five-link ricochet gait (release
22.3 deg, guess 13.7, -2.48, 7.93, -1.70, -5.64), each program with the arguments its
command passes it (`PROGRAMS`; each builder's docstring says which command):

* `solve`: the Newton solve, `solver.solve.solve_problem` (`jaxbrach solve`);
* `family`: the family Jacobian at the root, `stability.family.point_jacobian` (`solve`);
* `stride-map`: the stride map from the root, `stride.map._stride_jit` (`solve`'s
  verification, `judge.verify.verify_gait`);
* `search`: one chunk of the batched Newton, `searcher.batch._batch_chunk` (`jaxbrach
  search`, default `SearchSettings`: 256 guesses a call);
* `corrector`: one continuation step, `continuation.corrector.correct_one` (`jaxbrach
  continue FILE --param release`), timed on a pseudo-arclength step from the family's start.

Each is built as `infra.stored` builds a stored program: the raw function of its arguments'
arrays (`infra.exported.flat_function`), `jax.jit(f).trace(...)` and `.lower()` inside
`own_error_mode()` (NaN checks, as jaxbrach traces), `.compile(XLA_OPTIONS)`, each timed,
after `jax.clear_caches()` (no program reuses another's traces).  Reported: those seconds, the
HLO instructions of the compiled module (lines of `compiled.as_text()` with " = "), the
StableHLO ops of the lowered module (`stablehlo.*` and `chlo.*` operations, each function
once) and the warm run (median of --repeats calls after an untimed one).  No cache answers:
JAXBRACH_EXPORTED=off, JAXBRACH_CACHE_DIR a fresh temporary folder, JAX's persistent
compilation cache off.

Usage: python benchmarks/bench_compile.py [--json OUT] [--models ...] [--programs ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np
from jaxlib.mlir import ir

import jaxbrach as jb
from jaxbrach._compat.error_mode import own_error_mode
from jaxbrach.continuation import zero_flight as zf
from jaxbrach.continuation.corrector import CORRECTOR, Metric, correct_one, unit_scales
from jaxbrach.continuation.points import Continuation, Follower, to_point
from jaxbrach.continuation.run import continuation_problem
from jaxbrach.gait.problem import ShootingProblem, unknowns_from_mask
from jaxbrach.gait.shooting import initial_state
from jaxbrach.hybrid.phases import Integrator
from jaxbrach.infra.exported import array_leaves, flat_function, unflatten_out
from jaxbrach.infra.xla_options import XLA_OPTIONS
from jaxbrach.searcher import box_sample, energy_phase_grid
from jaxbrach.searcher.batch import CONVERGED, _batch_chunk, _static_args
from jaxbrach.searcher.layout import search_params
from jaxbrach.searcher.settings import SearchSettings
from jaxbrach.solver.newton import Newton
from jaxbrach.solver.results import result_name
from jaxbrach.solver.solve import make_params, solve_problem
from jaxbrach.stability.family import RANK_RTOL, point_jacobian
from jaxbrach.stride.map import STATUS_NAMES, StrideSettings, _stride_args, _stride_jit

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "bench_compile.json"
SEARCH_ENERGY = (0.5, 30.0)  # `jaxbrach search`'s default --energy (J)
FIVE_LINK_BOX = [(10, 17), (-5, 0), (5, 11), (-4, 0), (-8, -3)]  # bench_search.py's
CACHES = "off: JAXBRACH_EXPORTED=off, a fresh JAXBRACH_CACHE_DIR, no JAX persistent cache"


@dataclasses.dataclass(frozen=True)
class Case:
    """One gait: model, gait, guess of the mid-swing rates, release (deg), `--to` (deg)."""

    model: str
    gait: str
    guess: tuple[float, ...]
    release_deg: float | None
    continue_to: float

    @property
    def gait_args(self) -> str:
        release = f" --release {self.release_deg:g}" if self.release_deg is not None else ""
        return f"--gait {self.gait}{release}"


CASES = {
    "two-link": Case("two-link", "continuous", (1.55, 11.7), None, 60.0),
    "five-link": Case("five-link", "ricochet", (13.7, -2.48, 7.93, -1.70, -5.64), 22.3, 30.0),
}


@dataclasses.dataclass
class Program:
    """A raw function, the arguments a command calls its compiled program with, what they
    are, what a run gave (`summary` of its output) and, where the timed runs take other
    arguments than the trace, `warm(call) -> (their arguments, what they are)`."""

    fn: Callable
    args: tuple
    command: str
    inputs: str
    summary: Callable[[object], str]
    warm: Callable | None = None


class Context:
    """A case's model and gait, and its root (from the measured solve, else solved here)."""

    def __init__(self, case: Case):
        self.case, self.model, self.gait = case, jb.get_model(case.model), jb.Gait(case.gait)
        self.sol = None
        self.solve_cmd = f"jaxbrach solve {case.model} {case.gait_args} --guess ..."

    def root(self):
        if self.sol is None:  # not measured here: solved outside the measurements
            c = self.case
            self.sol = jb.solve(self.model, self.gait, list(c.guess), release_deg=c.release_deg)
            jax.clear_caches()
        return self.sol


# ------------------------------------------------------------------ the programs


def solve_program(ctx: Context) -> Program:
    """`jaxbrach solve MODEL --gait ... --guess ...`: the Newton solve (`solve_problem`)."""
    c, model, gait = ctx.case, ctx.model, ctx.gait
    p0, free = make_params(model, gait, list(c.guess), c.release_deg)
    anon = model.anonymous()
    unknowns = unknowns_from_mask(anon, gait, free)
    problem = ShootingProblem(anon.with_known_compliance(unknowns), gait, unknowns)

    def summary(sol) -> str:
        ctx.sol = sol  # the root the later programs start from
        return f"{result_name(sol.result)} in {int(sol.iterations)} Newton steps"

    args = (problem, problem.pack(p0), p0, Newton(), Integrator())
    return Program(solve_problem.__wrapped__, args, ctx.solve_cmd, "the guess", summary)


def family_program(ctx: Context) -> Program:
    """`jaxbrach solve` (its family dimension): the family Jacobian (`point_jacobian`)."""
    anon = ctx.model.anonymous().with_known_compliance()
    args = (anon, ctx.gait, jnp.asarray(ctx.root().params, float), Integrator())

    def summary(J) -> str:
        sv = np.linalg.svd(np.asarray(J), compute_uv=False)
        rank = int(np.sum(sv > RANK_RTOL * sv[0])) if sv.size and sv[0] > 0 else 0
        return f"{np.shape(J)} Jacobian, family dimension {np.shape(J)[1] - rank}"

    return Program(point_jacobian.__wrapped__, args, ctx.solve_cmd, "the root", summary)


def stride_program(ctx: Context) -> Program:
    """`jaxbrach solve` (its verification, `verify_gait`): the stride map (`_stride_jit`)."""
    model, gait, n = ctx.model, ctx.gait, ctx.model.n
    p = np.asarray(ctx.root().params)
    release = float(p[n]) if gait.ricochet else 0.0
    settings = StrideSettings(release_side=1.0)  # `verify_gait`'s
    args = _stride_args(model, initial_state(model, p[:n]), 0.0, gait.ricochet, release,
                        settings, None)  # fmt: skip

    def summary(r) -> str:
        status, err = STATUS_NAMES[int(r.status)], float(r.periodicity_error)
        return f"{status}, periodicity error {err:.1e}, {int(r.phases)} phases"

    inputs = "one stride from the root"
    return Program(_stride_jit.__wrapped__, args, ctx.solve_cmd, inputs, summary)


def search_program(ctx: Context) -> Program:
    """`jaxbrach search MODEL --gait ... --grid N`: one chunk of the batched Newton."""
    c, model, gait = ctx.case, ctx.model, ctx.gait
    settings = SearchSettings()
    size = settings.chunk  # one device: `chunk` rows per call
    if model.n == 2:
        guesses = energy_phase_grid(model, size, SEARCH_ENERGY)[0]
        inputs, grid = f"{size} guesses of the energy x phase grid {SEARCH_ENERGY} J", "N"
    else:
        guesses = box_sample(FIVE_LINK_BOX, size)
        inputs, grid = f"{size} guesses of a Halton sample of {FIVE_LINK_BOX}", "N --box ..."
    params, _, free = search_params(model, gait, guesses, c.release_deg, None)
    device = jax.local_devices()[0]
    strategy = settings.resolved_strategy(device.platform)
    anon = model.anonymous().with_known_compliance()
    args = (*_static_args(anon, gait, tuple(free), settings, strategy),
            jax.device_put(params[:size], device))  # fmt: skip
    inputs += f", strategy {strategy!r}, batch size {settings.resolved_batch_size(gait)}"

    def summary(out) -> str:
        return f"{int(np.sum(np.asarray(out[3]) == CONVERGED))} of {size} converged"

    command = f"jaxbrach search {c.model} {c.gait_args} --grid {grid}"
    return Program(_batch_chunk.__wrapped__, args, command, inputs, summary)


def corrector_program(ctx: Context) -> Program:
    """`jaxbrach continue FILE --param release --to X`: one corrector step (`correct`)."""
    c, gait, n = ctx.case, ctx.gait, ctx.model.n
    sol, anon, integ = ctx.root(), ctx.model.anonymous(), Integrator()
    ricochet = gait if gait.ricochet else jb.Gait("ricochet", crossing=gait.crossing)
    problem = continuation_problem(anon, ricochet, "release")
    # `run.prepare`: a ricochet gait starts at itself, scaled towards --to; a continuous
    # one at its ricochet family's zero-flight end (`zero_flight.first_point`, no target)
    target = math.radians(c.continue_to) if gait.ricochet else None
    p = np.asarray(sol.params, float)
    traced_at = p if gait.ricochet else np.append(p[:n], np.asarray(sol.half.y_section)[0])

    def args_of(fol: Follower, x_pred, a, b, tau_ref) -> tuple:
        arrays = (jnp.asarray(x_pred), jnp.asarray(a), jnp.asarray(b), jnp.asarray(tau_ref))
        return (fol.problem, *arrays, fol.point, fol.metric, CORRECTOR, fol.integ)

    def natural(point):
        """`branch.start`: corrected at its own release, oriented to a larger release."""
        x0 = np.asarray(problem.pack(jnp.asarray(point)))
        metric = Metric.make(unit_scales(problem, x0, target), Continuation().theta)
        fol = Follower(problem, jnp.asarray(point), metric, integ)
        e = np.eye(fol.K)[-1]
        return fol, args_of(fol, x0, e, float(x0[-1]), e)

    def warm(call):
        """A pseudo-arclength step (ds 0.05) from the family's first point, found as the
        command finds it (a continuous gait's: `zero_flight.zero_flight_start`, which
        compiles the release-by-rate Newton; outside the measurements)."""
        starts = [(traced_at, None)]
        if not gait.ricochet:
            starts = []
            for factor in zf.ZERO_FLIGHT_EPS:
                try:
                    _, tau0, pt = zf.zero_flight_start(problem, anon, ricochet, p[:n], (),
                                                       integ, factor)  # fmt: skip
                    starts.append((np.asarray(pt), tau0))
                except RuntimeError:
                    continue
        args = natural(traced_at)[1]
        for point, tau0 in starts:
            fol, args = natural(point)
            step = call(args)
            if result_name(step.result) == "successful":
                first = to_point(step, 0.0)
                if tau0 is not None:  # away from zero flight (`first_point`)
                    first = zf._oriented(first, tau0 / np.asarray(fol.metric.scale), fol.metric)
                pred = fol.arclength_args(first, Continuation().ds)
                rel = math.degrees(float(point[-1]))
                return args_of(fol, *pred), f"an arclength step from release {rel:.4g} deg"
        return args, "the natural correction of the start (it did not correct)"

    def summary(step) -> str:
        return f"{result_name(step.result)} in {int(step.steps)} Newton steps"

    command = f"jaxbrach continue FILE --param release --to {c.continue_to:g}"
    return Program(correct_one, natural(traced_at)[1], command, "", summary, warm)


PROGRAMS = {
    "solve": solve_program,
    "family": family_program,
    "stride-map": stride_program,
    "search": search_program,
    "corrector": corrector_program,
}


# ------------------------------------------------------------------ measuring


def stablehlo_ops(lowered) -> int:
    """The `stablehlo.*` and `chlo.*` operations of a lowered module (each function once)."""
    names = []
    lowered.compiler_ir("stablehlo").operation.walk(
        lambda op: names.append(op.name) or ir.WalkResult.ADVANCE
    )
    return sum(name.startswith(("stablehlo.", "chlo.")) for name in names)


def hlo_instructions(compiled) -> int:
    return sum(" = " in line for line in compiled.as_text().splitlines())


def measure(prog: Program, repeats: int) -> dict:
    """Trace, lower and compile `prog` as `infra.stored` does, then time warm runs."""
    jax.clear_caches()
    flat, specs, skeleton = flat_function(prog.fn, prog.args)
    with own_error_mode():
        t0 = time.perf_counter()
        traced = jax.jit(flat).trace(*specs)
        t1 = time.perf_counter()
        lowered = traced.lower()
        t2 = time.perf_counter()
    compiled = lowered.compile(dict(XLA_OPTIONS))
    t3 = time.perf_counter()

    def call(args):
        out = jax.block_until_ready(compiled(*array_leaves(args)))
        return unflatten_out(skeleton[0], out)

    args, inputs = prog.warm(call) if prog.warm is not None else (prog.args, prog.inputs)
    call(args)  # the first run, untimed
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = call(args)
        times.append(time.perf_counter() - t)
    return {
        "hlo_instructions": hlo_instructions(compiled),
        "stablehlo_ops": stablehlo_ops(lowered),
        "trace_s": t1 - t0,
        "lower_s": t2 - t1,
        "compile_s": t3 - t2,
        "run_ms": 1e3 * statistics.median(times),
        "run_ms_all": [1e3 * t for t in times],
        "function": f"{prog.fn.__module__}.{prog.fn.__qualname__}",
        "command": prog.command,
        "inputs": inputs,
        "result": prog.summary(out),
    }


def bench_model(case: Case, programs: list[str], repeats: int) -> list[dict]:
    ctx = Context(case)
    rows = []
    for name in programs:
        print(f"[{case.model}] {name} ...", file=sys.stderr, flush=True)
        try:
            row = measure(PROGRAMS[name](ctx), repeats)
        except (RuntimeError, ValueError, TypeError) as exc:  # in its row; the others go on
            row = {"error": f"{type(exc).__name__}: {exc}"}
        rows.append({"model": case.model, "program": name, **row})
    return rows


# ------------------------------------------------------------------ reporting


def machine_info() -> dict:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "jax_devices": [str(d) for d in jax.devices()],
        "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""),
        "EQX_ON_ERROR": os.environ.get("EQX_ON_ERROR"),
    }


COLUMNS = (  # (key, header, format)
    ("hlo_instructions", "HLO instructions", "d"),
    ("stablehlo_ops", "StableHLO ops", "d"),
    ("trace_s", "trace (s)", ".2f"),
    ("lower_s", "lower (s)", ".2f"),
    ("compile_s", "compile (s)", ".2f"),
    ("run_ms", "run (ms)", ".1f"),
)


def print_table(rows: list[dict]) -> None:
    head = ["model", "program", *(h for _, h, _ in COLUMNS)]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [r["model"], r["program"]]
        if "error" in r:
            cells += ["failed"] + ["—"] * (len(COLUMNS) - 1)
        else:
            cells += [format(r[k], f) for k, _, f in COLUMNS]
        print("| " + " | ".join(cells) + " |")
    for r in rows:
        what = r.get("error") or f"{r['function']}: {r['inputs']}; {r['result']}"
        print(f"  {r['model']} {r['program']}: {what}")


# ----------------------------------------------------------------------- main


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=str(DEFAULT_JSON), help="output JSON (default: %(default)s)")
    p.add_argument("--models", nargs="+", choices=list(CASES), default=list(CASES))
    p.add_argument("--programs", nargs="+", choices=list(PROGRAMS), default=list(PROGRAMS))
    p.add_argument("--repeats", type=int, default=3, help="timed warm runs (default 3)")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    programs = [name for name in PROGRAMS if name in args.programs]  # in the commands' order
    with tempfile.TemporaryDirectory(prefix="bench_compile_") as tmp:
        # nothing from a cache: no stored or exported programs, a fresh (unused) cache folder
        os.environ["JAXBRACH_EXPORTED"] = "off"
        os.environ["JAXBRACH_CACHE_DIR"] = tmp
        jax.config.update("jax_enable_compilation_cache", False)
        jax.devices()  # the backend started before any timing
        rows = [row for m in args.models for row in bench_model(CASES[m], programs, args.repeats)]
    report = {
        "kind": "compile",
        "machine": machine_info(),
        "date": datetime.date.today().isoformat(),
        "repeats": args.repeats,
        "settings": {"xla_options": XLA_OPTIONS, "caches": CACHES},
        "rows": rows,
    }
    print_table(rows)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json}", file=sys.stderr)
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
