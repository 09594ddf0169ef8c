"""Benchmark: where a command's (or a test run's) time goes in JAX tracing and compiling.

Runs COMMAND with a `sitecustomize` on PYTHONPATH that, in every Python process it starts
(test workers, subprocesses, notebook kernels), records once jaxbrach's stored programs are
imported (it takes the place of any other `sitecustomize` on the path):

* `jax.monitoring`'s duration events: tracing (`jaxpr_trace_duration`), lowering
  (`jaxpr_to_mlir_module_duration`) and XLA compiling (`backend_compile_duration`), each
  with its function's name, the process and the test (PYTEST_CURRENT_TEST) it ran for;
* every stored program (`jit(store=NAME)`) a process loaded or built, and its seconds.

Then it prints a table (the programs built, the seconds of each event kind, per test file
or per command) and writes the events as JSON.  Event seconds are wall seconds in their
process: a nested trace is counted in its parent's too, and where processes oversubscribe
the cores they overlap, so they can add up to more than the run's wall time.  This is how
CI's time was found to be nearly all tracing and compiling (and `test_distributed.py`'s
share of it: every cluster process compiled its own programs).

Usage: python benchmarks/compile_census.py [--json OUT] -- COMMAND ...
  e.g. python benchmarks/compile_census.py -- python -m pytest -q tests/test_distributed.py
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "compile_census.json"

_SITECUSTOMIZE = r"""
import importlib.machinery, json, os, sys, time
_LOG = os.path.join(os.environ["JAXBRACH_CENSUS_DIR"], f"{os.getpid()}.jsonl")
_ARGV = " ".join(sys.argv[:3])[:120]


def _write(**row):
    row.update(pid=os.getpid(), argv=_ARGV, test=os.environ.get("PYTEST_CURRENT_TEST", ""))
    with open(_LOG, "a") as f:
        f.write(json.dumps(row) + "\n")


def _patch(stored):
    import jax.monitoring

    def on_event(event, duration, **kw):
        if event.startswith("/jax/core/compile/"):
            _write(kind=event.rsplit("/", 1)[-1], name=kw.get("fun_name", ""), s=duration)

    jax.monitoring.register_event_duration_secs_listener(on_event)
    load_or_build = stored._load_or_build

    def logged(folder, name, jitted, args, key):
        existed = stored.program_path(folder, name, key).exists()
        t0 = time.perf_counter()
        out = load_or_build(folder, name, jitted, args, key)
        _write(kind="load" if existed else "build", name=name, s=time.perf_counter() - t0)
        return out

    stored._load_or_build = logged


class _Finder:
    def find_spec(self, fullname, path, target=None):
        if fullname != "jaxbrach.infra.stored":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is not None:
            run = spec.loader.exec_module

            def exec_module(module):
                run(module)
                _patch(module)

            spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, _Finder())
"""

KINDS = ("jaxpr_trace_duration", "jaxpr_to_mlir_module_duration", "backend_compile_duration")


def run(command: list[str]) -> tuple[int, float, list[dict]]:
    """COMMAND's exit status, wall seconds and recorded events."""
    with tempfile.TemporaryDirectory(prefix="jaxbrach-census-") as folder:
        (Path(folder) / "sitecustomize.py").write_text(_SITECUSTOMIZE)
        logs = Path(folder) / "events"
        logs.mkdir()
        path = os.pathsep.join(p for p in (folder, os.environ.get("PYTHONPATH")) if p)
        env = {**os.environ, "PYTHONPATH": path, "JAXBRACH_CENSUS_DIR": str(logs)}
        t0 = time.perf_counter()
        rc = subprocess.call(command, env=env)
        wall = time.perf_counter() - t0
        events = [json.loads(line) for f in logs.glob("*.jsonl") for line in f.open()]
    return rc, wall, events


def where(event: dict) -> str:
    """The test file an event ran for, else the process's command."""
    test = event["test"].split("::", 1)[0]
    return test or event["argv"] or "-"


def table(events: list[dict]) -> list[dict]:
    rows: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for e in events:
        r = rows[where(e)]
        r[e["kind"] + "_s"] += e["s"]
        if e["kind"] in ("build", "load"):
            r[e["kind"] + "s"] += 1
    out = [{"where": k, **v} for k, v in rows.items()]
    return sorted(out, key=lambda r: -sum(r.get(k + "_s", 0.0) for k in KINDS))


def print_table(rows: list[dict], wall: float) -> None:
    head = f"{'trace s':>9} {'lower s':>9} {'compile s':>9} {'built':>6} {'loaded':>6}  where"
    print(head)
    total = collections.Counter()
    for r in rows:
        vals = [r.get(k + "_s", 0.0) for k in KINDS]
        total.update(dict(zip(KINDS, vals)))
        print(f"{vals[0]:9.1f} {vals[1]:9.1f} {vals[2]:9.1f} {r.get('builds', 0):6d} "
              f"{r.get('loads', 0):6d}  {r['where']}")  # fmt: skip
    print(f"{total[KINDS[0]]:9.1f} {total[KINDS[1]]:9.1f} {total[KINDS[2]]:9.1f}  in all "
          f"(event seconds; the command took {wall:.1f} s of wall time)")  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", type=Path, default=DEFAULT_JSON, help="where the events go")
    p.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND ...")
    args = p.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        p.error("give the command to measure after --")
    rc, wall, events = run(command)
    rows = table(events)
    print_table(rows, wall)
    doc = {"kind": "compile-census", "command": command, "returncode": rc, "wall_s": wall,
           "rows": rows, "events": events}  # fmt: skip
    args.json.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"events written to {args.json}", file=sys.stderr)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
