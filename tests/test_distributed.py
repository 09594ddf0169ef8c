"""`search --distributed`: two local processes (a free port, gloo on CPU) give the results
of one; a process that dies, never joins or cannot reach the coordinator stops the others
in bounded time with one line."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from jaxbrach.reproduce.published import published_rates

from .pictures import assert_picture

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
GRID, CHUNK = 120, 16  # two-link energy x phase grid: small, several chunks per process
SEARCH = ["search", "two-link", "--gait", "continuous", "--no-figures", "--workers", "1"]
TIMEOUT = 5  # --cluster-timeout of the failure tests (s)
BOUND = 45  # ... and how soon after a failure every other process must have stopped (s)
PREFIX = "jaxbrach: error: --distributed: "


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)  # one CPU device per process
    return env


def _jaxbrach(*args, **kw) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "jaxbrach", *map(str, args)]
    return subprocess.Popen(
        cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, **kw
    )


def _cluster_args(port: int, n: int, i: int, timeout: float | None = None) -> list[str]:
    out = ["--distributed", "--coordinator", f"127.0.0.1:{port}", "--num-processes", n]
    out += ["--process-id", i] + ([] if timeout is None else ["--cluster-timeout", timeout])
    return [str(x) for x in out]


def _lines(text: str) -> list[str]:
    """Non-empty stderr lines, the progress bar's (carriage-return) updates dropped."""
    out = []
    for line in text.splitlines():
        line = line.rsplit("\r", 1)[-1].strip()
        if line and "guesses/s" not in line:
            out.append(line)
    return out


@pytest.fixture(scope="module")
def launched(tmp_path_factory):
    """`benchmarks/launch_local.py -n 2 -- search ... --json --out DIR`, started at once (it
    runs while the reference and the library-API cluster run): (process, DIR)."""
    folder = tmp_path_factory.mktemp("launched") / "o"
    args = SEARCH + ["--grid", GRID, "--chunk", CHUNK, "--json", "--no-progress", "--out", folder]
    launcher = [sys.executable, str(ROOT / "benchmarks" / "launch_local.py"), "-n", "2", "--"]
    proc = subprocess.Popen(
        launcher + [str(a) for a in args],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    yield proc, folder
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def reference(launched):
    """The one-process search of the grid (this process; the compilation cache on, as the
    command line has it: tests/conftest.py switches it on)."""
    from jaxbrach.gait.gaits import Gait
    from jaxbrach.model.builders import get_model
    from jaxbrach.searcher import SearchSettings, energy_phase_grid, search

    model = get_model("two-link")
    guesses, _, _ = energy_phase_grid(model, GRID, (0.5, 30.0))  # the command's default range
    settings = SearchSettings(chunk=CHUNK, workers=1)
    return search(model, Gait("continuous"), guesses, settings=settings)


def test_importing_any_module_starts_no_backend():
    """A `--distributed` command joins its cluster before any JAX computation, after its
    imports: no jaxbrach module may run a JAX operation when imported (one did: an
    optimistix result table built at import, with `Enumeration.promote`)."""
    code = textwrap.dedent("""
        import importlib, pkgutil, jaxbrach
        from jax._src import xla_bridge
        for m in pkgutil.walk_packages(jaxbrach.__path__, "jaxbrach."):
            if not m.name.endswith("__main__"):
                importlib.import_module(m.name)
                assert not xla_bridge.backends_are_initialized(), m.name
        print("none")
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env())
    assert done.returncode == 0 and done.stdout.strip() == "none", done.stderr[-2000:]


def test_two_processes_match_one_process(tmp_path, launched, request):
    """Per-guess codes and roots, labels and gaits of a 2-process search (library API)
    equal a one-process `search` of the same grid."""
    port, out = _free_port(), tmp_path / "two.npz"
    job = [sys.executable, str(HERE / "distributed_job.py"), f"127.0.0.1:{port}", "2"]
    procs = [
        subprocess.Popen(
            job + [str(i), str(GRID), str(CHUNK), str(out)],
            env=_env(),
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    ref = request.getfixturevalue("reference")  # while the cluster runs
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert _lines(errs[1]) and "process 1 of 2" in _lines(errs[1])[-1]
    got = np.load(out)
    assert int(got["devices"]) == 2
    np.testing.assert_array_equal(got["code"], ref.batch.code)
    conv = ref.batch.converged
    assert conv.sum() > 10
    np.testing.assert_array_equal(got["params"][conv], ref.batch.params[conv])
    np.testing.assert_array_equal(got["residual"][conv], ref.batch.residual[conv])
    np.testing.assert_array_equal(got["labels"], ref.labels)
    rates = np.array([s["rates"] for s in ref.solutions])
    assert rates.shape == got["rates"].shape and len(rates) >= 1
    np.testing.assert_allclose(got["rates"], rates, rtol=0, atol=1e-12)


def test_command_two_processes_through_launcher(launched, reference):
    """`benchmarks/launch_local.py -n 2 -- search ... --json --out DIR`: process 0's JSON
    (codes, gaits) is the one-process search's, with processes 2 and 2 devices; DIR is
    written (search.json, a solution file per gait); the other process prints one line on
    stderr and nothing on stdout."""
    proc, folder = launched
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    b = json.loads(out)
    assert (b["processes"], b["devices"], b["n_guesses"]) == (2, 2, GRID)
    assert b["codes"] == reference.batch.counts()
    assert [s["rates"] for s in b["solutions"]] == [s["rates"] for s in reference.solutions]
    saved = json.loads((folder / "search.json").read_text())
    assert saved["processes"] == 2 and saved["codes"] == b["codes"]
    assert len(list(folder.glob("solution-*.json"))) == len(b["solutions"])
    lines = _lines(err)
    assert len(lines) == 1 and lines[0].startswith("jaxbrach: process 1 of 2: searched"), lines


def _start_cluster(n: int, timeout: float, grid: int = 6000) -> list[subprocess.Popen]:
    """n processes of a search long enough to kill one mid-run, returned once process 0
    has finished a chunk (so every process has joined, and process 0 has its chunk program:
    on a cold compilation cache compiling it takes longer than the bound the failure tests
    allow for noticing a loss, which process 0 does between chunks)."""
    port = _free_port()
    args = SEARCH + ["--grid", grid, "--chunk", CHUNK, "--json"]
    procs = [_jaxbrach(*args, *_cluster_args(port, n, i, timeout)) for i in range(n)]
    seen = ""
    while not re.search(r"\] [1-9][0-9]*/[0-9]+ guesses", seen):  # process 0's progress bar
        ch = procs[0].stderr.read(1)
        assert ch, f"process 0 ended early: {procs[0].wait()} {seen}"
        seen += ch
    return procs


def test_killed_process_stops_the_others():
    """SIGKILL of process 2 of 3 mid-run: process 0 stops within the timeout (+ a chunk),
    exit 1, one line naming process 2, no JSON; it tells process 1, which stops too (exit
    1, one line) -- unless process 1 had finished its share and sent its results before
    process 0 noticed (exit 0, its one summary line: on a warm compilation cache its share
    can take less than the timeout)."""
    procs = _start_cluster(3, TIMEOUT)
    procs[2].kill()
    t0 = time.monotonic()
    outs = [p.communicate(timeout=120) for p in procs[:2]]
    elapsed = time.monotonic() - t0
    procs[2].wait()
    assert procs[0].returncode == 1 and procs[1].returncode in (0, 1), outs
    assert elapsed < BOUND, elapsed
    lost = "process 2 of 3 fell silent (no heartbeat for"
    lines0, lines1 = _lines(outs[0][1]), _lines(outs[1][1])
    assert len(lines0) == 1 and lines0[0].startswith(f"{PREFIX}{lost}"), lines0
    if procs[1].returncode == 1:  # told by process 0
        assert len(lines1) == 1 and lines1[0].startswith(
            f"{PREFIX}process 0 stopped the search: {lost}"
        ), lines1
    else:  # its share was done before the loss was noticed
        assert len(lines1) == 1 and "results sent to process 0" in lines1[0], lines1
    assert outs[0][0] == outs[1][0] == ""


def test_killed_process_0_stops_the_other():
    """SIGKILL of process 0 (the coordinator) mid-run: the runtime ends process 1 at once,
    with its own message ("... another task died")."""
    procs = _start_cluster(2, TIMEOUT)
    procs[0].kill()
    t0 = time.monotonic()
    out, err = procs[1].communicate(timeout=120)
    assert time.monotonic() - t0 < BOUND
    procs[0].wait()
    assert procs[1].returncode not in (0, None)
    assert "task died" in err, err[-2000:]
    assert out == ""


def test_join_failures_are_one_line_exit_2(capsys):
    """A process that never joins (process 0 alone), a port in use (process 0) and an
    unreachable coordinator (process 1): exit 2, one line, within the timeout (+ start-up)."""
    from jaxbrach.cli import main

    t0 = time.monotonic()
    alone = _jaxbrach(*SEARCH, *_cluster_args(_free_port(), 2, 0, 2))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        used = busy.getsockname()[1]
        assert main([*SEARCH, *_cluster_args(used, 2, 0, TIMEOUT)]) == 2
        in_use = capsys.readouterr().err
    assert main([*SEARCH, *_cluster_args(_free_port(), 2, 1, 1)]) == 2
    unreachable = capsys.readouterr().err
    out, never = alone.communicate(timeout=120)
    assert alone.returncode == 2 and out == ""
    assert time.monotonic() - t0 < BOUND
    for err, expect in (
        (never, "not every process joined the cluster at 127.0.0.1:"),
        (in_use, f"cannot open the coordinator on port {used}"),
        (unreachable, "cannot reach the coordinator 127.0.0.1:"),
    ):
        lines = _lines(err)
        assert len(lines) == 1 and lines[0].startswith(PREFIX) and expect in lines[0], lines


@pytest.mark.parametrize(
    "args, message",
    [
        (["--process-id", "1"], "--process-id needs --distributed"),
        (["--distributed", "--resume", "--out", "x"], "--resume is for one-process searches"),
        (
            [
                "--distributed",
                "--coordinator",
                "nohost",
                "--num-processes",
                "2",
                "--process-id",
                "0",
            ],
            "--coordinator takes HOST:PORT",
        ),
        (
            [
                "--distributed",
                "--coordinator",
                "127.0.0.1:1",
                "--num-processes",
                "2",
                "--process-id",
                "2",
            ],
            "--process-id must be in 0..N-1",
        ),
    ],
)
def test_bad_cluster_arguments(args, message, capsys):
    from jaxbrach.cli import main

    assert main([*SEARCH, *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


# --- continue FILE... and simulate --grid across processes ------------------------------
RIGID = list(published_rates("rigid-body", "continuous"))
STARTS = (RIGID, [10.0, -9.9], [9.5, -9.4])  # corrected at their rate 1: 3 families
CONTINUE = ["--param", "rate:1", "--to", "9.7", "--strides", "1", "--max-points", "6"]
CONTINUE += ["--start-anyway"]  # two of STARTS are corrected at their rate 1: no gaits yet
SIM_GRID = ["--grid", "energy=-1e-3:1e-3:2", "--grid", "rate=2:0:0.002:2", "--strides", "1"]


def _gait(path: Path, rates=RIGID) -> Path:
    path.write_text(json.dumps({"model": "rigid-body", "gait": "continuous", "rates": rates}))
    return path


@pytest.fixture(scope="module")
def batched_jobs(tmp_path_factory):
    """`continue` over 3 solution files (a folder: rigid-body gaits of 3 families) and
    `simulate --grid` 2 x 2, each on 2 local processes, all started at once:
    {"continue" | "simulate": (processes, output folder)}, and the inputs."""
    root = tmp_path_factory.mktemp("batched")
    fams = root / "fams"
    fams.mkdir()
    for k, rates in enumerate(STARTS):
        _gait(fams / f"solution-{k + 1}.json", rates)
    gait = _gait(root / "rigid.json")
    out_c, out_s = root / "continue", root / "simulate"
    argv = {
        "continue": ["continue", fams, *CONTINUE, "--save-points", "--save", out_c / "final.json"],
        "simulate": ["simulate", gait, *SIM_GRID],
    }
    jobs = {}
    for name, out in (("continue", out_c), ("simulate", out_s)):
        port = _free_port()
        args = [*argv[name], "--json", "--no-progress", "--out", out]
        jobs[name] = ([_jaxbrach(*args, *_cluster_args(port, 2, i)) for i in range(2)], out)
    yield jobs, fams, gait
    for procs, _ in jobs.values():
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()


def _finish(procs) -> list[tuple[str, str]]:
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    return outs


def _same_numbers(a, b, path="") -> None:
    """Equal JSON values, floats to 1e-12 (relative or absolute)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            _same_numbers(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same_numbers(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-12), path
    else:
        assert a == b, path


def test_continue_files_on_two_processes_match_one_process(batched_jobs, tmp_path, capsys):
    """`continue FOLDER ... --distributed` (3 families over 2 processes): process 0's JSON
    (every family, in file order) and files (--save, --save-points, atlas.png) are those
    of one process; process 1 prints one line on stderr and nothing on stdout."""
    from jaxbrach.cli import main

    jobs, fams, _ = batched_jobs
    one = tmp_path / "one"
    argv = ["continue", str(fams), *CONTINUE, "--save-points", "--save", str(one / "final.json")]
    assert main([*argv, "--json", "--no-progress", "--out", str(one)]) == 0
    ref = json.loads(capsys.readouterr().out)
    procs, two = jobs["continue"]
    (out0, err0), (out1, err1) = _finish(procs)
    got = json.loads(out0)
    assert got["processes"] == 2 and len(got["families"]) == 3
    assert [f["n_points"] for f in ref["families"]] == [f["n_points"] for f in got["families"]]
    assert all(f["ended"] == "reached" for f in got["families"])
    _same_numbers(ref["families"], got["families"])
    names = sorted(Path(f).name for f in ref["files"])
    assert sorted(Path(f).name for f in got["files"]) == names and "atlas.png" in names
    for name in names:
        if name.endswith(".json"):
            _same_numbers(
                json.loads((one / name).read_text()), json.loads((two / name).read_text())
            )
    lines = _lines(err1)
    assert out1 == "" and len(lines) == 1, err1
    assert lines[0].startswith("jaxbrach: process 1 of 2: continued 1 of 3 families"), lines


def test_simulate_grid_on_two_processes_matches_one_process(batched_jobs, tmp_path, capsys):
    """`simulate FILE --grid ... --distributed` (2 x 2 points, each process a batch of 2,
    one process one of 4): process 0's JSON (every point's outcome and numbers) is one
    process's, and it writes the stability map; process 1 prints one line on stderr."""
    from jaxbrach.cli import main

    jobs, _, gait = batched_jobs
    assert main(["simulate", str(gait), *SIM_GRID, "--json", "--no-progress"]) == 0
    ref = json.loads(capsys.readouterr().out)
    procs, two = jobs["simulate"]
    (out0, err0), (out1, err1) = _finish(procs)
    got = json.loads(out0)
    assert got["processes"] == 2 and got["figure"] == str(two / "stability-map.png")
    assert_picture(two / "stability-map.png")
    assert [e["outcome"] for e in got["map"]] == [e["outcome"] for e in ref["map"]]
    for key in ("map", "outcomes", "grid", "result", "rates"):
        _same_numbers(ref[key], got[key])
    lines = _lines(err1)
    assert out1 == "" and len(lines) == 1, err1
    assert lines[0].startswith("jaxbrach: process 1 of 2: simulated 2 of 4 grid points")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["continue", "{gait}", "--param", "rate:1", "--to", "9.7", "--distributed"],
         "--distributed splits several solution files"),
        (["simulate", "{gait}", "--distributed"], "--distributed splits the points of a --grid"),
        (["simulate", "{gait}", "--process-id", "1"], "--process-id needs --distributed"),
        (["continue", "{gait}", "{gait}", "--param", "rate:1", "--coordinator", "h:1"],
         "--coordinator needs --distributed"),
    ],
)  # fmt: skip
def test_batched_commands_refuse_bad_distributed_use(argv, message, tmp_path, capsys):
    """One file to continue, or one simulation, is no distributed job: exit 2, one line
    (before any cluster is joined)."""
    from jaxbrach.cli import main

    gait = str(_gait(tmp_path / "rigid.json"))
    assert main([a.replace("{gait}", gait) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
