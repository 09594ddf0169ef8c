"""equinox's error mode: NaN checks in the programs jaxbrach traces (stored and loaded ones
too), the user's own mode everywhere else, whichever is imported first, on every thread,
before and after a solve; an EQX_ON_ERROR that the user sets wins (`_compat/error_mode.py`)."""

import inspect
import json
import os
import subprocess
import sys
import textwrap
import threading

import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

from jaxbrach._compat import error_mode

# One process: a user's checks and jaxbrach's, the same check (message, shape) in both, so
# that a trace cached by one would be reused by the other; `helper` is a library's jitted
# function with a check inside, called by both.
SCRIPT = textwrap.dedent("""
    import json, logging, os, sys
    from pathlib import Path
    order, step, folder = sys.argv[1], sys.argv[2], Path(sys.argv[3])
    if order == "equinox-first":
        import equinox
    import jaxbrach as jb
    import equinox as eqx, equinox._errors, jax, jax.monitoring, jax.numpy as jnp
    from jaxbrach.infra import disk, exported, stored
    from jaxbrach.infra.jit import jit

    out = {"env": os.environ.get("EQX_ON_ERROR"), "mode": equinox._errors.EQX_ON_ERROR}
    uncached, traced = [], []
    class Uncached(logging.Handler):  # jax declines to cache a program with host callbacks
        def emit(self, record):
            if "host callbacks" in record.getMessage():
                uncached.append(str(record.args[0]))
    logging.getLogger("jax._src.compiler").addHandler(Uncached())
    logging.getLogger("jax._src.compiler").setLevel(logging.DEBUG)
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: traced.append(kw.get("fun_name"))
        if event.endswith("jaxpr_trace_duration") else None)
    jb.enable_compilation_cache()  # honours JAXBRACH_CACHE_DIR, as the CLI does

    helper = eqx.filter_jit(lambda x: eqx.error_if(x, x > 0, "boom"))
    def users(x):
        return 2.0 * eqx.error_if(x, x > 0, "boom") + helper(x)
    def users_again(x):
        return users(x) + 1.0
    def users_end(x):
        return users(x) * 2.0
    def ours(x):
        return 3.0 * eqx.error_if(x, x > 0, "boom") + helper(x)
    def outcome(f, *args):
        try:
            return repr(float(f(*args)))  # NaN (or a number): the check did not raise
        except Exception as e:  # equinox's error (filter_jit) or jax's (jax.jit)
            return "raised" if "boom" in str(e) else f"{type(e).__name__}: {e}"
    x = jnp.array(1.0)
    out["user"] = outcome(eqx.filter_jit(users), x)
    out["ours"] = outcome(jit(ours), x)  # jaxbrach's program, traced after the user's
    out["user_again"] = outcome(jax.jit(users_again), x)  # and before this
    if step == "store":  # a solve, traced here (JAXBRACH_EXPORTED=off: no stored programs)
        sol = jb.solve("two-link", "continuous", [1.55, 11.7])
        out["solve"] = [bool(sol.converged), [float(p) for p in sol.params]]
        out["user_after_solve"] = outcome(jax.jit(users_end), x)
    if step in ("store", "load"):  # jaxbrach's stored programs: traced here, or loaded
        disk.programs_dir = lambda: folder / "programs"
        exported.exported_dir = lambda: folder / "exported"
        traced.clear()
        out["stored"] = outcome(jit(store="error-mode")(ours), x)
        program = exported.exported_program("error-mode", ours, (x,))
        out["exported"] = outcome(program.lower(x).compile(), x)
        out["flat_traced"] = traced.count("flat")  # stored._build, exported_program
        out["files"] = sorted(p.parent.name for p in folder.glob("*/error-mode-*.bin"))
        out["user_end"] = outcome(eqx.filter_jit(users_end), x)
    out["uncached"] = sorted(set(uncached))
    out["equinox_own"] = not any(  # no wrapper left in place
        hasattr(getattr(equinox._errors, n), "_jaxbrach_wrapper")
        for n in ("branched_error_if_impl", "branched_error_if_impl_jit"))
    out["env_after"] = os.environ.get("EQX_ON_ERROR")
    print(json.dumps(out))
""")

RAISED = "raised"  # with the check's message


def _run(order: str, step: str, folder, user_mode: str | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}
    env["JAX_PLATFORMS"] = "cpu"
    env["JAXBRACH_EXPORTED"] = "off"  # the solve is traced in the process
    env.setdefault("JAXBRACH_CACHE_DIR", str(folder / "cache"))  # CI's, where it has one
    if user_mode is not None:
        env["EQX_ON_ERROR"] = user_mode
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, order, step, str(folder)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_nan_checks_in_jaxbrachs_programs_only(tmp_path):
    """Two processes: the first (equinox imported first) traces jaxbrach's programs, a
    solve among them, and stores two (`infra.stored`, `infra.exported`); the second
    (jaxbrach first) loads those without tracing them.  jaxbrach's checks give NaN (and its
    programs go into the persistent compilation cache); the user's raise, before, between
    and after, although they are the same checks; nothing of equinox's is left changed."""
    store = _run("equinox-first", "store", tmp_path)
    load = _run("jaxbrach-first", "load", tmp_path)
    for out in (store, load):
        assert out["env"] is None and out["env_after"] is None and out["mode"] == "raise"
        assert out["user"] == out["user_again"] == out["user_end"] == RAISED
        assert out["ours"] == out["stored"] == out["exported"] == "nan"
        assert out["equinox_own"]
        assert out["uncached"] and all("users" in name for name in out["uncached"])
        assert out["files"] == ["exported", "programs"]
    assert store["solve"][0] and store["solve"][1] == pytest.approx([1.55052, 11.73304], 1e-5)
    assert store["user_after_solve"] == RAISED
    assert store["flat_traced"] == 2 and load["flat_traced"] == 0  # stored, then loaded


@pytest.mark.parametrize("order", ["equinox-first", "jaxbrach-first"])
def test_users_error_mode_is_kept(order, tmp_path):
    """EQX_ON_ERROR set by the user: that mode, for jaxbrach's programs too."""
    out = _run(order, "checks", tmp_path, "raise")
    assert out["mode"] == "raise" and out["env"] == out["env_after"] == "raise"
    assert out["user"] == out["user_again"] == out["ours"] == RAISED


def _check(x):
    return eqx.error_if(x, x > 0, "thread check")


def test_other_threads_keep_their_mode():
    """While a thread is inside `own_error_mode()` (the wrappers in place), another thread
    traces the same check in equinox's own mode; the checks a thread traces inside the
    block are NaN checks, and equinox's functions are its own again after the last block."""
    import equinox._errors as errors

    mode = error_mode.jaxbrach_mode()
    if mode is None:
        pytest.skip("EQX_ON_ERROR is set in this environment")
    originals = (errors.branched_error_if_impl, errors.branched_error_if_impl_jit)
    inside, release, got = threading.Event(), threading.Event(), {}

    def jaxbrach_thread():
        with error_mode.own_error_mode():
            got["ours"] = float(jax.jit(lambda x: 3.0 * _check(x))(jnp.array(1.0)))
            inside.set()
            release.wait(60)

    worker = threading.Thread(target=jaxbrach_thread)
    worker.start()
    try:
        assert inside.wait(60)
        assert errors.branched_error_if_impl_jit is not originals[1]  # wrapped meanwhile
        assert error_mode.current_mode() is None  # this thread: not inside a block
        with pytest.raises(Exception, match="thread check"):
            jax.block_until_ready(jax.jit(lambda x: 2.0 * _check(x))(jnp.array(1.0)))
    finally:
        release.set()
        worker.join()
    assert got["ours"] != got["ours"]  # NaN
    assert (errors.branched_error_if_impl, errors.branched_error_if_impl_jit) == originals


def test_other_equinox_sources_are_left_alone():
    """Where equinox's functions no longer have the lines the wrappers rely on (another
    version), nothing is wrapped."""
    import equinox._errors as errors

    call = inspect.getsource(errors.branched_error_if)
    impl = inspect.getsource(errors.branched_error_if_impl)
    assert error_mode.source_matches(call, impl)  # equinox 0.13.8, installed
    assert not error_mode.source_matches(call.replace("on_error=on_error", "on_error"), impl)
    assert not error_mode.source_matches(call, impl.replace("EQX_ON_ERROR", "MODE"))
