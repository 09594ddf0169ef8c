"""Stored programs (`jit(store=...)`, jaxbrach/infra/stored.py): bit-identical to the
traced program, not retraced by a later process, rebuilt where damaged, loaded in the
background by `preload`; and the two jaxlib bugs its workarounds are for, reproduced."""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import equinox as eqx
import jax
import numpy as np
import pytest

import jaxbrach
from jaxbrach.infra import disk as _disk
from jaxbrach.infra import exported as _exported
from jaxbrach.infra import stored as _stored
from jaxbrach.infra.jit import jit


def _fresh_process(monkeypatch, folder=None):
    """Forget the programs this process compiled or loaded (as a new process would); store
    programs in `folder` (None: the store is off)."""
    monkeypatch.setattr(_stored, "_COMPILED", {})
    monkeypatch.setattr(_stored, "_UNSTORABLE", set())
    monkeypatch.setattr(_disk, "programs_dir", lambda: folder)


def _solve():
    return jaxbrach.solve("two-link", "continuous", [2.0, -1.0])


def _fields(sol):
    """Every array of the solution (half stride, result code and model included)."""
    return [np.asarray(x) for x in jax.tree.leaves(eqx.filter(sol, eqx.is_array))]


def _assert_same(want, got):
    for a, b in zip(want, got, strict=True):
        np.testing.assert_array_equal(a, b)


def test_stored_solve_is_bit_identical_and_not_retraced(tmp_path, monkeypatch):
    folder = tmp_path / "programs"
    _fresh_process(monkeypatch, None)
    traced = _fields(_solve())  # the plain jitted program
    _fresh_process(monkeypatch, folder)
    first = _fields(_solve())  # traced, compiled, stored
    assert len(list(folder.glob("solve-*.bin"))) == 1
    _fresh_process(monkeypatch, folder)
    calls = []
    monkeypatch.setattr(_exported, "_flatten_out", lambda out: calls.append(1) or (_ for _ in ()))
    loaded = _solve()  # from the file: `fn` not traced again (it would call _flatten_out)
    assert not calls
    assert loaded.model is not None and loaded.converged  # the skeleton put back
    _assert_same(traced, first)
    _assert_same(traced, _fields(loaded))


def test_damaged_stored_program_is_compiled_again(tmp_path, monkeypatch):
    folder = tmp_path / "programs"
    _fresh_process(monkeypatch, folder)
    want = _fields(_solve())
    (path,) = folder.glob("solve-*.bin")
    path.write_bytes(b"not a program")
    _fresh_process(monkeypatch, folder)
    with pytest.warns(RuntimeWarning, match="cannot load the stored program"):
        got = _fields(_solve())
    _assert_same(want, got)
    _fresh_process(monkeypatch, folder)  # and stored again, whole
    _assert_same(want, _fields(_solve()))


@jit(store="test-small")
def _small(x):
    return 2.0 * x + 1.0


def _small_file_loads(folder, x, match=None):
    """Call `_small` in a fresh process (its stored program in `folder`): the result, after
    exactly one warning matching `match`, or none where `match` is None."""
    import warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        out = np.asarray(_small(x))
    mine = [w for w in seen if "stored program" in str(w.message)]
    if match is None:
        assert not mine, [str(w.message) for w in mine]
    else:
        assert len(mine) == 1 and re.search(match, str(mine[0].message)), mine
    return out


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="no user ids on this system")
def test_only_this_users_own_stored_programs_are_loaded(tmp_path, monkeypatch):
    """A stored program is a pickle (it runs code as it loads): a file another user owns,
    or that others may write, is refused, built anew and stored again as this user's, with
    one warning; the same for a traced program (`exported`)."""
    folder, x = tmp_path / "programs", np.arange(3.0)
    _fresh_process(monkeypatch, folder)
    want = np.asarray(_small(x))
    (path,) = folder.glob("test-small-*.bin")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600  # written for this user alone
    path.chmod(0o666)
    _fresh_process(monkeypatch, folder)
    got = _small_file_loads(folder, x, r"other users may write to it \(mode 0o666\)")
    np.testing.assert_array_equal(got, want)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600  # stored again
    _fresh_process(monkeypatch, folder)
    np.testing.assert_array_equal(_small_file_loads(folder, x), want)  # loaded, silently
    uid = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: uid + 1)  # as if another user had written it
    _fresh_process(monkeypatch, folder)
    got = _small_file_loads(folder, x, f"belongs to another user \\(uid {uid}\\)")
    np.testing.assert_array_equal(got, want)
    monkeypatch.setattr(os, "getuid", lambda: uid)
    # a traced program (the search's chunk) alike
    monkeypatch.setattr(_exported, "exported_dir", lambda: tmp_path / "exported")
    monkeypatch.setattr(_exported, "_LOADED", {})
    args = (jax.numpy.arange(3.0),)
    first = _exported.exported_program("test-small", _small.__wrapped__, args)
    (traced,) = (tmp_path / "exported").glob("test-small-*.bin")
    assert stat.S_IMODE(traced.stat().st_mode) == 0o600
    traced.chmod(0o646)
    monkeypatch.setattr(_exported, "_LOADED", {})
    with pytest.warns(RuntimeWarning, match="other users may write to it"):
        again = _exported.exported_program("test-small", _small.__wrapped__, args)
    for prog in (first, again):
        np.testing.assert_array_equal(np.asarray(prog.lower(*args).compile()(*args)), want)
    assert stat.S_IMODE(traced.stat().st_mode) == 0o600


def test_program_that_cannot_be_stored_runs_traced(tmp_path, monkeypatch):
    from jax.experimental import serialize_executable

    def refuse(compiled):
        raise ValueError("Compilation does not support serialization")

    _fresh_process(monkeypatch, None)
    want = _fields(_solve())
    _fresh_process(monkeypatch, tmp_path / "programs")
    monkeypatch.setattr(serialize_executable, "serialize", refuse)
    with pytest.warns(RuntimeWarning, match="cannot store the program 'solve'"):
        got = _fields(_solve())
    _assert_same(want, got)
    assert not list((tmp_path / "programs").glob("*.bin"))


def test_preload_loads_in_the_background_and_a_call_waits_for_it(tmp_path, monkeypatch):
    import threading

    from jaxbrach.solver.solve import solve_problem

    folder = _disk.programs_dir() or tmp_path / "programs"  # the session's: built once
    _fresh_process(monkeypatch, folder)
    problem_args = _solve_args(monkeypatch)  # what `solve` passes to its program (stored)
    want = _fields(_solve())
    _fresh_process(monkeypatch, folder)
    loads = []
    load = _stored._load
    monkeypatch.setattr(
        _stored, "_load", lambda path: loads.append(threading.current_thread().name) or load(path)
    )
    _stored.preload(solve_problem, *problem_args)
    _stored._JOBS.join()
    assert loads == ["jaxbrach-preload"]  # loaded on the background thread
    got = _fields(_solve())  # finds it there: not loaded twice
    assert loads == ["jaxbrach-preload"]
    _assert_same(want, got)


_EXIT_WHILE_COMPILING = """
import sys, time
import jax.numpy as jnp
import jaxbrach
from jaxbrach.infra import stored
from jaxbrach.infra.jit import jit

jaxbrach.enable_compilation_cache(sys.argv[1])


def chain(x, n):
    for k in range(n):  # unrolled: a program that takes a while to compile
        x = jnp.sin(1.0001 * x + k) + jnp.cos(x)
    return x


first = jit(lambda x: chain(x, 300), store="exit-first")  # ~1-3 s to build
second = jit(lambda x: chain(x, 10), store="exit-second")
stored.preload(first, jnp.zeros(4))
stored.preload(second, jnp.zeros(4))
time.sleep(0.5)  # the script ends here, with `first` still compiling
"""


def test_a_script_that_ends_while_a_preload_compiles_exits_cleanly(tmp_path):
    """The preload thread is a daemon: a script (or a test session) that ended while it was
    inside XLA was aborted at interpreter teardown (exit 134, "FATAL: exception not
    rethrown").  At exit the program being compiled is waited for and stored; the preloads
    not started are dropped."""
    p = subprocess.run(
        [sys.executable, "-c", _EXIT_WHILE_COMPILING, str(tmp_path / "cache")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0 and "FATAL" not in p.stderr, (p.returncode, p.stderr[-2000:])
    names = sorted(f.name.split("-")[1] for f in (tmp_path / "cache").glob("programs/*.bin"))
    assert names == ["first"]  # finished; `second` never started


def _solve_args(monkeypatch):
    """The arguments `jaxbrach.solve` passes to its stored program (recorded from a call)."""
    seen = []
    program = _stored._program

    def record(name, jitted, args):
        seen.append(args)
        return program(name, jitted, args)

    monkeypatch.setattr(_stored, "_program", record)
    _solve()
    monkeypatch.setattr(_stored, "_program", program)
    return seen[0]


def test_preloads_are_the_programs_the_report_runs(tmp_path, monkeypatch):
    """`preload_report` and `preload_family_dimension` load exactly the programs that
    `solution_report` and `family_dimension` then run (the same keys: nothing loaded twice,
    nothing preloaded in vain).  In the test session's own folder (loading what other tests
    stored is as good a check of the keys as compiling them all again here, ~40 s)."""
    from jaxbrach.judge.report import preload_report, solution_report
    from jaxbrach.stability.family import family_dimension, preload_family_dimension

    _fresh_process(monkeypatch, _disk.programs_dir() or tmp_path / "programs")
    sol = _solve()
    model, gait = sol.model, sol.gait
    solved = set(_stored._COMPILED)
    preload_report(model, gait)
    preload_family_dimension(model, gait)
    _stored._JOBS.join()  # every preload done
    preloaded = set(_stored._COMPILED) - solved
    solution_report(model, gait, sol)
    family_dimension(model, gait, sol.params)
    assert set(_stored._COMPILED) - solved == preloaded
    # stride map, segment, kinematics, energy, family Jacobian, mid-swing mass matrix
    assert len(preloaded) == 6


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )


_PRELUDE = """
    import tempfile
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_compilation_cache_dir", tempfile.mkdtemp())
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
    from jax.experimental import serialize_executable as se
    from jaxbrach.infra import stored

    def f(x):
        for i in range(8):
            x = jnp.sin(x * (i + 1)) + jnp.concatenate([x[1:], x[:1]])
        return jnp.sum(x)

    spec = jax.ShapeDtypeStruct((16,), jnp.float64)

    def run(blob):
        c = se.deserialize_and_load(*blob, execution_devices=jax.devices()[:1])
        try:
            return float(c(np.ones(16)))
        except Exception as e:
            return type(e).__name__ + ": " + str(e)
"""


def test_cache_answered_compiles_are_not_stored():
    """jaxlib 0.10.2 serialises an executable that the persistent compilation cache
    answered without its kernels (the first print); `_fresh_compile` compiles anew, also
    where its own salted key was cached before (the retry; the second and third)."""
    out = _run(
        _PRELUDE
        + """
    fresh = run(se.serialize(jax.jit(f).lower(spec).compile()))
    jax.clear_caches()
    print(run(se.serialize(jax.jit(f).lower(spec).compile())) == fresh)
    for _ in range(2):
        jax.clear_caches()
        print(run(se.serialize(stored._fresh_compile(jax.jit(f).lower(spec), "abcdef12"))) == fresh)
    """
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["False", "True", "True"], out.stdout


def test_lapack_workaround_is_needed_and_scoped(tmp_path):
    """A process that only loads a stored program with a LAPACK call segfaults without
    `disk.initialize_lapack` (jax-ml/jax#28908), and runs it with it; the workaround runs
    only where a stored program is loaded."""
    code = f"""
    import pickle, sys
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    from jaxbrach.infra import stored, exported
    path = {str(tmp_path / "solve.bin")!r}
    if sys.argv[1] == "store":
        fn = lambda a, b: jnp.linalg.solve(a, b)
        prog, data = stored._build(fn, (jnp.eye(3), jnp.ones(3)), "0123456789")
        open(path, "wb").write(data)
    else:
        calls = []
        from jax._src.lax import linalg
        real = linalg.initialize_lapack
        linalg.initialize_lapack = lambda: calls.append(1) or real()
        if sys.argv[1] == "bare":
            from jaxbrach.infra import disk
            disk.initialize_lapack = lambda: None
        from pathlib import Path
        prog = stored._load(Path(path))
        print(len(calls), prog(2 * np.eye(3), np.ones(3)).tolist())
    """

    def run(mode):
        return subprocess.run(
            [sys.executable, "-c", textwrap.dedent(code), mode],
            capture_output=True,
            text=True,
            timeout=120,
        )

    assert run("store").returncode == 0
    ok = run("load")
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert ok.stdout.split(maxsplit=1) == ["1", "[0.5, 0.5, 0.5]\n"]
    assert run("bare").returncode == -11  # SIGSEGV: remove the workaround once this fails


_SECOND_PROCESS = """
import json, sys
from jaxbrach.cli.main import main
from jaxbrach.infra import stored
built, build = [], stored._build  # the programs this process traces and compiles itself
stored._build = lambda fn, args, key: built.append(key) or build(fn, args, key)
rc = main(json.loads(sys.argv[1]))
mine = {"rc": rc, "programs": len(stored._COMPILED), "built": built}
print(json.dumps({**mine, "diffrax": "diffrax" in sys.modules}))
"""


def _command_twice(tmp_path, first: list[str], second: list[str]):
    """`jaxbrach FIRST --json` then `jaxbrach SECOND --json`, each in a new process, with the
    compilation cache of CI where set, else a fresh one: both reports, what the second
    process loaded and built (`built`: the keys it traced and compiled itself; not the
    folder's files, which another test worker sharing CI's cache may add to meanwhile),
    and the stored files each one left."""
    import json

    cache = os.environ.get("JAXBRACH_CACHE_DIR") or str(tmp_path / "cache")
    env = {**os.environ, "JAXBRACH_CACHE_DIR": cache}

    def run(argv):
        p = subprocess.run(
            [sys.executable, "-c", _SECOND_PROCESS, json.dumps([*argv, "--json"])],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        report, mine = (json.loads(line) for line in p.stdout.strip().splitlines()[-2:])
        stored = {(f.name, f.stat().st_mtime_ns) for f in Path(cache).glob("programs/*.bin")}
        return report, mine, stored

    (one, _, after_one), (two, mine, after_two) = run(first), run(second)
    return one, two, mine, after_one, after_two


def test_a_second_solve_process_loads_every_program_and_traces_none(tmp_path):
    """End to end, as `jaxbrach solve` runs: the second process (other rates: the same
    programs) loads every program the first one stored (it stores none anew), solves to the
    same digits, and never imports diffrax (`hybrid.phases`: only tracing needs it).  The
    compilation cache of CI where set (warm: ~5 s), else a fresh one (~16 s cold)."""
    solve = ["solve", "two-link", "--gait", "continuous", "--guess"]
    first, second, mine, before, after = _command_twice(
        tmp_path, [*solve, "1.55,11.7"], [*solve, "1.5,11.6"]
    )
    assert mine["rc"] == 0 and mine["programs"] >= 5  # solve, family, stride map, ...
    assert mine["built"] == [] and set(after) >= set(before)  # every one loaded, none built
    assert not mine["diffrax"]
    np.testing.assert_allclose(second["rates"], first["rates"], rtol=1e-10)


def test_a_second_continue_process_loads_its_step_program(tmp_path):
    """`jaxbrach continue` runs one compiled continuation step per point
    (`continuation.corrector.correct`, stored as "continuation-step"): a second process
    loads it with every other program (stores none anew) and follows the same branch bit
    for bit (the whole JSON but the elapsed time)."""
    gait = tmp_path / "rigid.json"
    gait.write_text('{"model": "rigid-body", "gait": "continuous", "rates": [9.0, -8.94693865402]}')
    argv = ["continue", str(gait), "--param", "rate:1", "--to", "9.7", "--max-points", "4"]
    argv += ["--strides", "1", "--no-figures", "--no-progress", "--out", str(tmp_path / "out")]
    first, second, mine, before, after = _command_twice(tmp_path, argv, argv)
    assert any(name.startswith("continuation-step-") for name, _ in before)
    assert mine["rc"] == 0 and mine["built"] == [] and set(after) >= set(before)
    assert len(first["branch"]) >= 2 and first["branch"][-1]["iterations"] > 0  # corrected
    first.pop("elapsed_s"), second.pop("elapsed_s")
    assert second == first


def test_a_second_stability_process_loads_its_floquet_program(tmp_path):
    """`jaxbrach stability` linearises the stride map in one compiled program
    (`stability.floquet._linearize`, stored as "floquet-jacobian"; before, an eager jacfwd
    of the stride map that every process traced anew): a second process loads it with
    every other program (stores none anew) and gives the same multipliers bit for bit."""
    gait = tmp_path / "rigid.json"
    gait.write_text('{"model": "rigid-body", "gait": "continuous", "rates": [9.0, -8.94693865402]}')
    argv = ["stability", str(gait), "--no-fd"]
    first, second, mine, before, after = _command_twice(tmp_path, argv, argv)
    assert any(name.startswith("floquet-jacobian-") for name, _ in before)
    assert mine["rc"] == 0 and mine["built"] == [] and set(after) >= set(before)
    assert first["kind"] == "elliptic" and len(first["multipliers"]) == 2
    first.pop("elapsed_s", None), second.pop("elapsed_s", None)
    assert second == first


def test_building_a_solve_on_the_host_runs_no_jax_program():
    """`infra.arrays`: a fresh process builds a model (with parameters set), its derived
    quantities, the Newton's unknowns and the verification's stride-map arguments with
    NumPy, not as eager jax operations (each its own traced and lowered program: 5-45 ms);
    `ShootingProblem.pack` still gives a jax array (put on the device: no program)."""
    out = _run(
        """
        import numpy as np
        import jax
        import jaxbrach as jb
        from jaxbrach.stride.map import StrideSettings, _stride_args
        from jaxbrach.gait.problem import ShootingProblem, unknowns_from_mask
        from jaxbrach.gait.shooting import Gait, initial_state
        from jaxbrach.solver.solve import make_params

        lowered = []
        jax.monitoring.register_event_duration_secs_listener(
            lambda event, secs, **kw: lowered.append(event)
            if event == "/jax/core/compile/jaxpr_to_mlir_module_duration" else None
        )
        model = jb.get_model("five-link", {"torso.mass": 3.0, "g": 9.7})
        gait = Gait("ricochet")
        rates = [13.7, -2.48, 7.93, -1.70, -5.64]
        p0, free = make_params(model, gait, rates, 22.3)
        anon = model.anonymous()
        problem = ShootingProblem(anon, gait, unknowns_from_mask(anon, gait, free))
        u = problem.pack(p0)
        y = initial_state(model, p0[:5])
        args = _stride_args(model, y, 0.0, True, 0.389, StrideSettings(release_side=1.0), None)
        derived = [model.total_mass, model.arm_reach, model.masses, model.g]
        print(len(lowered), type(u).__name__, u.tolist() == rates, p0[5] == np.deg2rad(22.3))
        """
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["0", "ArrayImpl", "True", "True"]  # pack: a jax array


_SLOW_BUILD = """
import json, sys, time
import jax.numpy as jnp
import jaxbrach
from jaxbrach.infra import stored
from jaxbrach.infra.jit import jit
jaxbrach.enable_compilation_cache(sys.argv[1])
built, build = [], stored._build
stored._build = lambda fn, args, key: built.append(key) or build(fn, args, key)
@jit(store="test-slow")
def slow(x):
    print("tracing", flush=True)  # inside the build, so inside its lock
    time.sleep(float(sys.argv[2]))  # the build takes this long at least
    return 3.0 * x - 1.0
out = slow(jnp.arange(3.0))
print(json.dumps({"built": len(built), "out": out.tolist()}))
"""


def test_two_processes_wanting_one_program_compile_it_once(tmp_path):
    """Two processes that need the same stored program at once (the processes of a
    `--distributed` run, two notebooks): the first compiles it, the second waits for its
    file (`disk.building`) and loads it instead of compiling it too; the same numbers."""
    import json

    cache = tmp_path / "cache"

    def start(delay):
        return subprocess.Popen(
            [sys.executable, "-c", _SLOW_BUILD, str(cache), str(delay)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    first = start(6.0)  # traced for 6 s inside the lock; the second asks meanwhile
    assert first.stdout.readline().strip() == "tracing"  # the first holds the lock
    second = start(0.0)
    outs = [p.communicate(timeout=120) for p in (first, second)]
    assert [p.returncode for p in (first, second)] == [0, 0], [e[-2000:] for _, e in outs]
    one, two = (json.loads(o.strip().splitlines()[-1]) for o, _ in outs)
    assert (one["built"], two["built"]) == (1, 0)  # one compile between them
    assert one["out"] == two["out"] == [-1.0, 2.0, 5.0]
    assert len(list(cache.glob("programs/test-slow-*.bin"))) == 1
