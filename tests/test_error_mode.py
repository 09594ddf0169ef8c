"""equinox's error mode under jaxbrach: NaN, whichever is imported first; the user's wins."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import json, os, sys
    if sys.argv[1] == "equinox-first":
        import equinox
    import jaxbrach
    import equinox as eqx, equinox._errors, jax.numpy as jnp
    check = eqx.filter_jit(lambda x: eqx.error_if(x, x > 0, "boom"))
    try:
        out = repr(float(check(jnp.array(1.0))))
    except Exception as e:
        out = f"{type(e).__name__}: {e}"
    print(json.dumps({"mode": equinox._errors.EQX_ON_ERROR,
                      "env": os.environ.get("EQX_ON_ERROR"), "out": out}))
""")


def _run(order: str, user_mode: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"}  # conftest set it
    env["JAX_PLATFORMS"] = "cpu"
    if user_mode is not None:
        env["EQX_ON_ERROR"] = user_mode
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, order],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("order", ["equinox-first", "jaxbrach-first"])
def test_error_mode_is_nan_whatever_the_import_order(order):
    out = _run(order, None)
    assert out["mode"] == "nan" and out["env"] == "nan"
    assert out["out"] == "nan"  # the check gave NaN, it did not raise


@pytest.mark.parametrize("order", ["equinox-first", "jaxbrach-first"])
def test_users_error_mode_is_kept(order):
    out = _run(order, "raise")
    assert out["mode"] == "raise" and out["env"] == "raise"
    assert "boom" in out["out"] and out["out"] != "nan"  # the check raised
