"""An interrupted search (SIGINT or SIGTERM) keeps its finished chunks; --resume completes it.

The searches run in subprocesses (the console script's `entry`), interrupted once a few chunks are
on disk; they inherit JAXBRACH_CACHE_DIR, so with a warm cache they load the stored chunk
program instead of tracing it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ARGS = ["two-link", "--gait", "continuous", "--grid", "600", "--chunk", "32"]
FLAGS = ["--no-progress", "--no-figures", "--json"]
CHUNKS_BEFORE_SIGNAL = 3  # chunk files on disk before the signal is sent
TIMEOUT_S = 300


# The console script, with Ctrl-C's usual handler: a child of a background job inherits
# SIGINT ignored, and Python then installs none (a preexec_fn would fork a JAX process).
ENTRY = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from jaxbrach.cli.main import entry; entry()"
)


def _cmd(out, *extra, args=ARGS):
    return [sys.executable, "-c", ENTRY, "search", *args, "--out", str(out), *FLAGS, *extra]


def _run(out, *extra, args=ARGS):
    return subprocess.run(
        _cmd(out, *extra, args=args),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        env=dict(os.environ),
    )


def _interrupt(out, sig):
    """Start a search into `out`, send `sig` once a few chunks are saved; (rc, stdout, stderr)."""
    proc = subprocess.Popen(
        _cmd(out),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    deadline = time.monotonic() + TIMEOUT_S
    chunks = out / "search-chunks"
    while len(list(chunks.glob("chunk-*.npz"))) < CHUNKS_BEFORE_SIGNAL:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no chunk saved in time"
        time.sleep(0.02)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    return proc.returncode, stdout, stderr


def _check_partial(out, rc, stdout, stderr):
    assert rc == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxbrach: interrupted:"), stderr
    assert "Traceback" not in stderr
    doc = json.loads((out / "search.json").read_text())
    assert doc["partial"] is True and json.loads(stdout)["partial"] is True
    finished = doc["finished_chunks"]
    assert len(finished) >= CHUNKS_BEFORE_SIGNAL and len(finished) < doc["n_chunks"] == 19
    assert doc["definition"]["grid"] == 600 and doc["definition"]["chunk_rows"] == 32
    assert doc["n_searched"] == 32 * len(finished)
    on_disk = sorted(int(f.stem[6:]) for f in (out / "search-chunks").glob("chunk-*.npz"))
    assert on_disk == finished  # the record names exactly the chunks saved
    return doc


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """An uninterrupted in-process search (JSON), run with a SIGTERM handler of ours set:
    the search's own handler must be gone afterwards."""
    from jaxbrach.cli import main

    def ours(signum, frame):  # pragma: no cover - never sent
        raise AssertionError("not sent")

    before = signal.signal(signal.SIGTERM, ours)
    out = tmp_path_factory.mktemp("whole")
    try:
        t0 = time.perf_counter()
        rc = main(["search", *ARGS, "--out", str(out), *FLAGS[:2]])
        wall = time.perf_counter() - t0
        after = signal.getsignal(signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, before)
    assert rc == 0 and after is ours
    assert not (out / "search-progress.json").exists() and not (out / "search-chunks").exists()
    doc = json.loads((out / "search.json").read_text())
    assert doc["partial"] is False
    return doc, wall


def _same_solutions(a, b):
    assert len(a) == len(b) > 0
    for s, t in zip(a, b, strict=True):
        assert s["count"] == t["count"]
        np.testing.assert_allclose(s["rates"], t["rates"], rtol=0, atol=1e-10)


def test_sigint_saves_a_partial_search_that_resume_completes(tmp_path, uninterrupted):
    whole, whole_s = uninterrupted
    partial = _check_partial(tmp_path, *_interrupt(tmp_path, signal.SIGINT))
    assert partial["polished"] and partial["n_distinct"] >= 1
    t0 = time.perf_counter()
    res = _run(tmp_path, "--resume")
    resume_s = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["partial"] is False and doc["n_guesses"] == 600
    assert doc["n_converged"] == whole["n_converged"] and doc["codes"] == whole["codes"]
    _same_solutions(doc["solutions"], whole["solutions"])
    assert json.loads((tmp_path / "search.json").read_text())["partial"] is False
    assert not (tmp_path / "search-progress.json").exists()
    print(f"uninterrupted {whole_s:.1f} s in process, resume {resume_s:.1f} s (subprocess)")


def test_sigterm_is_an_interrupt_and_resume_checks_the_search(tmp_path):
    _check_partial(tmp_path, *_interrupt(tmp_path, signal.SIGTERM))
    other = [*ARGS[:-3], "700", *ARGS[-2:]]  # --grid 700
    res = _run(tmp_path, "--resume", args=other)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "grid is 600 there, 700 here" in lines[0], res.stderr
    assert json.loads((tmp_path / "search.json").read_text())["partial"] is True  # untouched


def test_resume_needs_an_interrupted_search(tmp_path, capsys):
    from jaxbrach.cli import main

    assert main(["search", *ARGS, "--resume", *FLAGS]) == 2  # no --out
    assert "--resume needs --out DIR" in capsys.readouterr().err
    assert main(["search", *ARGS, "--out", str(tmp_path), "--resume", *FLAGS]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no interrupted search" in err[0]
