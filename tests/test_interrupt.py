"""Interrupted `continue`, `homotopy` and `simulate` (SIGINT or SIGTERM) print what they had
done, marked partial, write their --save / --save-points files whole, say so in one line
on stderr and exit 130 (there is no resume for these: `search --resume` is in
tests/test_resume.py).

Each command runs in a subprocess (the console script's `entry`, with Ctrl-C's usual
handler, as in tests/test_resume.py), interrupted once its progress line shows it has made
progress; the subprocesses inherit JAXBRACH_CACHE_DIR (a warm cache: stored programs).
"""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

import jaxbrach as jb
from jaxbrach.cli.main import main
from jaxbrach.infra.interrupt import interrupts_raised
from jaxbrach.reproduce.published import published_rates

TIMEOUT_S = 240
TWO_CONT = tuple(published_rates("two-link", "continuous"))

# The console script, with Ctrl-C's usual handler: a child of a background job inherits
# SIGINT ignored, and Python then installs none.
ENTRY = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from jaxbrach.cli.main import entry; entry()"
)


def test_interrupts_raised_is_scoped_and_outlives_a_gc_callback():
    """SIGTERM and Ctrl-C raise KeyboardInterrupt inside the block only; one that lands in
    a gc callback (where Python would drop the exception, as it did in jax's
    _xla_gc_callback: jax-ml/jax#18246) is raised once the callback has returned."""
    term, intr = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    landed, armed = [], []

    def callback(phase, info):  # a signal that arrives while a gc callback runs
        # armed inside the block only: an automatic collection between appending the
        # callback and entering the block sent it outside (seen once in CI: DID NOT RAISE)
        if phase == "start" and armed and not landed:
            landed.append(phase)
            signal.raise_signal(signal.SIGTERM)  # its handler runs here, in this frame

    for sig in (signal.SIGTERM, signal.SIGINT):
        with pytest.raises(KeyboardInterrupt), interrupts_raised():
            assert signal.getsignal(sig) not in (term, intr)
            os.kill(os.getpid(), sig)
            time.sleep(5)
    gc.callbacks.append(callback)
    try:
        with pytest.raises(KeyboardInterrupt, match="signal 15"), interrupts_raised():
            armed.append(True)
            gc.collect()
            assert landed  # returned from the callback, the interrupt not yet raised
            time.sleep(5)  # the signal sent again: raised here
    finally:
        gc.callbacks.remove(callback)
    assert signal.getsignal(signal.SIGTERM) is term and signal.getsignal(signal.SIGINT) is intr


@pytest.fixture(scope="module")
def two_file(tmp_path_factory):
    """The published two-link continuous gait as a solution file (by `jaxbrach solve`)."""
    f = tmp_path_factory.mktemp("two") / "two.json"
    argv = ["solve", "two-link", "--gait", "continuous", "--guess", ",".join(map(str, TWO_CONT))]
    assert main([*argv, "--save", str(f), "--json"]) == 0
    return f


def _interrupt(argv, marker: str, sig=signal.SIGINT):
    """Run `jaxbrach ARGV`, send `sig` once `marker` is on its stderr (a progress line:
    progress made); (rc, JSON document on stdout, stderr lines)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", ENTRY, *map(str, argv)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,  # universal newlines: a progress line's \r reads as \n
        env=dict(os.environ),
    )
    err: list[str] = []
    reader = threading.Thread(
        target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True
    )
    reader.start()
    deadline = time.monotonic() + TIMEOUT_S
    while marker not in "".join(err):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            reader.join(5)
            pytest.fail(f"no {marker!r} before the end: rc {proc.poll()}, stderr {''.join(err)}")
        time.sleep(0.05)
    proc.send_signal(sig)
    out = proc.stdout.read()  # not communicate(): the reader thread alone reads stderr
    proc.wait(timeout=TIMEOUT_S)
    reader.join(5)
    lines = [ln for ln in "".join(err).splitlines() if ln.strip()]
    return proc.returncode, json.loads(out), lines


def _check_common(rc, doc, lines, command: str):
    assert rc == 130, lines
    assert doc["partial"] is True
    assert doc["environment"]["versions"]["jaxbrach"] == jb.__version__
    last = lines[-1]  # the one-line summary, after the progress lines
    assert last.startswith(f"jaxbrach: interrupted: {command}: "), lines[-3:]
    assert "no resume" in last
    assert not any("Traceback" in ln for ln in lines)


def _no_temporary_files(folder):
    assert not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


def test_interrupted_continue_keeps_its_branch_points(two_file, tmp_path):
    save, out = tmp_path / "final.json", tmp_path / "out"
    argv = ["continue", two_file, "--param", "release", "--to", "120", "--ds", "0.005",
            "--max-points", "300", "--json", "--save", save, "--out", out]  # fmt: skip
    argv.append("--save-points")
    rc, doc, lines = _interrupt(argv, " points 3 ")
    _check_common(rc, doc, lines, "continue")
    assert doc["ended"] == "interrupted" and doc["model"] == "two-link"
    n = doc["n_points"]
    assert n >= 3 and len(doc["branch"]) == n
    params = [p["param"] for p in doc["branch"]]
    assert params == sorted(params) and params[-1] < 120  # towards --to, not there
    assert doc["final"]["rates"] == doc["branch"][-1]["rates"] and not doc["final"]["verified"]
    assert f"{n} branch points so far" in lines[-1] and "0/1 families finished" in lines[-1]
    # --save: the last point reached, a whole solution file marked partial
    model, gait, saved = jb.load_solution(save)
    assert gait.ricochet and saved["partial"] is True
    assert saved["rates"] == doc["final"]["rates"]
    assert sorted(p.name for p in out.glob("point-*.json")) == sorted(
        f"point-{i + 1}.json" for i in range(n)
    )
    assert not (out / "branch.png").exists()  # no figure of a partial branch
    assert set(doc["files"]) == {str(save), *(str(p) for p in out.glob("point-*.json"))}
    _no_temporary_files(tmp_path)


def test_terminated_homotopy_keeps_its_legs(two_file, tmp_path):
    save = tmp_path / "final.json"
    argv = ["homotopy", two_file, "--to", "five-link", "--json", "--save", save]
    rc, doc, lines = _interrupt(argv, " points 3 ", signal.SIGTERM)
    _check_common(rc, doc, lines, "homotopy")
    assert doc["ended"] == "interrupted" and doc["final"] is None
    assert doc["path"][0] == "torso.com" and doc["legs"][-1]["ended"] == "interrupted"
    assert len(doc["steps"]) == sum(leg["n_points"] for leg in doc["legs"]) >= 3
    assert all(s["leg"] in doc["path"] for s in doc["steps"])
    assert not save.exists()  # no target-model gait reached: nothing to save
    _no_temporary_files(tmp_path)


def test_interrupted_simulate_keeps_its_strides(two_file):
    argv = ["simulate", two_file, "--strides", "500", "--perturb", "energy=0.001", "--json"]
    rc, doc, lines = _interrupt(argv, "stride 3/500")
    _check_common(rc, doc, lines, "simulate")
    n = len(doc["strides"])
    assert 3 <= n < 500 and doc["strides_requested"] == 500
    assert f"{n}/500 strides done" in lines[-1]
    assert all(s["status"] == "successful" for s in doc["strides"])
    assert doc["outcome"] in ("settled", "decaying", "missed", "bounded", "periodic")
    assert doc["reason"]  # a sentence for the strides done


def test_terminated_simulate_grid_keeps_its_finished_batches(two_file, tmp_path):
    out = tmp_path / "map"
    argv = ["simulate", two_file, "--strides", "2", "--grid", "energy=-0.01:0.01:40",
            "--batch", "2", "--json", "--out", out]  # fmt: skip
    rc, doc, lines = _interrupt(argv, "points 4/40", signal.SIGTERM)  # batch 2 begun
    _check_common(rc, doc, lines, "simulate")
    n = doc["points_done"]
    assert doc["points_total"] == 40 and 2 <= n < 40 and n % 2 == 0  # whole batches
    assert len(doc["map"]) == n and sum(doc["outcomes"].values()) == n
    assert f"{n}/40 grid points done" in lines[-1]
    assert not (out / "stability-map.png").exists()
