"""Batched search: finds the published gait, deduplicates, codes poisoned members, devices."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
import warnings

import jax
import numpy as np
import pytest
from jax.sharding import PartitionSpec as P

import jaxbrach as jb
from jaxbrach.gait.gaits import Gait
from jaxbrach.infra.pool import run_pool
from jaxbrach.reproduce.published import published_rates
from jaxbrach.searcher import (
    CONVERGED,
    DEDUP_BATCH_TOL,
    NO_SECTION,
    NONFINITE,
    OUT_OF_RANGE,
    SearchSettings,
    batch_newton,
    box_sample,
    canonical,
    deduplicate,
    energy_phase_grid,
    mid_swing_kinetic_energy,
    search,
)
from jaxbrach.searcher.layout import padded_chunk

from .pictures import assert_picture

PUBLISHED_TWO_LINK = published_rates("two-link", "continuous")
SETTINGS = SearchSettings(chunk=64)


@pytest.fixture(scope="module")
def small_search():
    model = jb.two_link()
    rates, E, phi = energy_phase_grid(model, 120, (4.0, 16.0))
    return model, rates, E, phi, search(model, Gait("continuous"), rates, settings=SETTINGS)


def test_grid_is_the_energy_phase_grid():
    model = jb.two_link()
    rates, E, phi = energy_phase_grid(model, 50, (1.0, 9.0))
    assert rates.shape == (50, 2)
    np.testing.assert_allclose(mid_swing_kinetic_energy(model, rates), E, rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(rates[:, 0], rates[:, 1]), phi, atol=1e-12)
    assert phi.min() >= 0 and phi.max() <= np.pi
    with pytest.raises(ValueError, match="two-rate"):
        energy_phase_grid(jb.five_link(), 10)


def test_search_finds_published_two_link_gait(small_search):
    model, rates, E, phi, res = small_search
    found = np.array([s["rates"] for s in res.solutions])
    d = np.min(np.max(np.abs(found - PUBLISHED_TWO_LINK), axis=1))
    assert d < 1e-9
    for s in res.solutions:
        assert s["residual"] <= 1e-10 and s["forward"] and s["count"] >= 1
        assert s["verified_on"] == "stride map"
    # every converged guess is attributed to a reported solution
    assert np.all(res.labels[res.batch.converged] >= 0)
    assert sum(s["count"] for s in res.solutions) == int(np.sum(res.batch.converged))


def test_inexact_newton_accepts_only_roots_at_the_batch_tolerance(small_search):
    """The batch integrates loosely far from a root (SearchSettings.loose_tol) but accepts a
    root only from a step at the integrator's own tolerance: plain Newton (loose_tol = rtol,
    the same compiled program) accepts every such root at its first evaluation (no Newton
    step applied), and both find the same gaits from the same grid."""
    model, rates, *_ = small_search
    gait = Gait("continuous")
    plain = dataclasses.replace(SETTINGS, loose_tol=SETTINGS.integrator.rtol)
    inexact = batch_newton(model, gait, rates, settings=SETTINGS)
    assert np.sum(inexact.converged) >= 0.5 * len(rates)
    again = batch_newton(model, gait, inexact.params[inexact.converged], settings=plain)
    assert np.all(again.converged) and np.all(again.steps == 0)
    np.testing.assert_array_equal(again.residual, inexact.residual[inexact.converged])
    exact = batch_newton(model, gait, rates, settings=plain)
    gaits = [deduplicate(r.params[r.converged], tol=1e-5)[0] for r in (inexact, exact)]
    assert len(gaits[0]) == len(gaits[1])
    for g in gaits[0]:
        assert np.min(np.max(np.abs(canonical(gaits[1]) - canonical(g[None])), axis=1)) < 1e-5
    # roughly the same basins: the converged fractions agree to a few percent
    assert abs(np.sum(inexact.converged) - np.sum(exact.converged)) <= 0.05 * len(rates)


def test_polish_and_a_second_search_compile_nothing(small_search):
    """Tolerances are traced: the polish runs the batch's own program, and a second search
    (other guesses, same settings) reuses every compiled program."""
    import jax.monitoring

    model, *_ = small_search
    compiles = []

    def listen(event, duration, **kw):
        if event.endswith("backend_compile_duration"):
            compiles.append(kw.get("fun_name", event))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        rates, _, _ = energy_phase_grid(model, 50, (5.0, 12.0))
        res = search(model, Gait("continuous"), rates, settings=SETTINGS)
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert res.solutions and all(s["residual"] <= 1e-10 for s in res.solutions)
    assert compiles == []


def test_no_duplicates_including_mirror_images(small_search):
    *_, res = small_search
    found = canonical(np.array([s["rates"] for s in res.solutions]))
    for i in range(len(found)):
        for j in range(i):
            assert np.max(np.abs(found[i] - found[j])) > 1e-6
    # mirror images are merged by the deduplication itself
    x = np.array([[1.0, 2.0, 3.0], [-1.0, -2.0, -3.0], [1.0 + 1e-9, 2.0, 3.0], [1.0, 2.5, 3.0]])
    reps, labels, counts = deduplicate(x)
    assert len(reps) == 2 and list(labels) == [0, 0, 0, 1] and list(counts) == [3, 1]


def test_poisoned_members_get_codes():
    model = jb.two_link()
    good = np.array([[1.55, 11.7], [3.5, 10.2]])
    bad = np.array([[np.nan, 1.0], [1e4, 1.0], [0.0, 0.0], [np.inf, -np.inf]])
    res = batch_newton(
        model, Gait("continuous"), np.concatenate([good, bad, good]), settings=SETTINGS
    )
    codes = list(res.code)
    assert codes[:2] == [CONVERGED, CONVERGED] and codes[-2:] == [CONVERGED, CONVERGED]
    assert codes[2] == NONFINITE and codes[5] == NONFINITE
    assert codes[3] == OUT_OF_RANGE  # |rate| above the box
    assert codes[4] == NO_SECTION  # at rest: theta1 never turns
    assert np.all(np.isfinite(res.params[res.converged]))
    assert np.all(res.residual[res.converged] <= SETTINGS.newton.residual_tol)
    np.testing.assert_allclose(res.params[0], PUBLISHED_TWO_LINK, atol=1e-5)
    np.testing.assert_array_equal(res.params[:2], res.params[-2:])


def test_box_sample_and_ricochet_batch():
    box = [(9.0, 11.0), (3.0, 4.0), (-7.5, -6.5)]
    g = box_sample(box, 16)
    assert (
        g.shape == (16, 3) and np.all(g >= [b[0] for b in box]) and np.all(g <= [b[1] for b in box])
    )
    res = batch_newton(
        jb.three_link(), Gait("ricochet"), g, release_deg=20.0, settings=SearchSettings(chunk=16)
    )
    assert np.sum(res.converged) >= 8
    reps, _, _ = deduplicate(res.params[res.converged][:, :3], tol=1e-5)
    assert len(reps) == 1
    # the published three-link ricochet (docs/published-gaits.md) to the batch's accuracy
    # (max |residual| <= 1e-6 from Tsit5 at 1e-7: the rates to ~1e-5; the search's polish
    # gives 1e-10)
    published = list(published_rates("three-link", "ricochet"))
    np.testing.assert_allclose(reps[0], published, atol=1e-5)


def _run_on_host_devices(script: str, n: int, *args: str) -> dict:
    """Run `script` in a fresh process with `n` forced host devices; its last line (JSON)."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n}")
    p = subprocess.run(
        [sys.executable, "-c", script, *args], capture_output=True, text=True, env=env, timeout=900
    )
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


DEVICE_CODE = textwrap.dedent("""
    import json, sys
    import numpy as np, jax, jaxbrach as jb
    from jaxbrach.searcher import SearchSettings, batch_newton, box_sample, energy_phase_grid
    from jaxbrach.gait.shooting import Gait
    def device_run():
        rates, _, _ = energy_phase_grid(jb.two_link(), 40, (4.0, 16.0))
        res = batch_newton(jb.two_link(), Gait("continuous"), rates,
                           settings=SearchSettings(chunk=8))
        vm = batch_newton(jb.two_link(), Gait("continuous"), rates,
                          settings=SearchSettings(chunk=8, strategy="vmap"))
        box = box_sample([(9.0, 11.0), (3.0, 4.0), (-7.5, -6.5)], 6)
        ric = batch_newton(jb.three_link(), Gait("ricochet"), box, release_deg=20.0,
                           settings=SearchSettings(chunk=2))
        return {"devices": [res.devices, vm.devices, ric.devices],
                "params": res.params.tolist(), "code": res.code.tolist(),
                "vmap_params": vm.params.tolist(), "vmap_code": vm.code.tolist(),
                "ricochet_params": ric.params.tolist(), "ricochet_code": ric.code.tolist()}
""")
DEVICE_SCRIPT = DEVICE_CODE + "print(json.dumps(device_run()))\n"


def test_results_do_not_depend_on_device_count():
    """One device, or two forced host devices (one `shard_map` program over both): the same
    codes and the same roots, continuous (two-link, "map" and "vmap") and ricochet
    (three-link).  XLA optimises the partitioned program a little differently, so the roots
    agree to the batch's accuracy, not bit for bit: measured, "map" two-link bit-identical,
    three-link ricochet within 2e-13, "vmap" two-link within 1.3e-6 (round-off moved a
    Newton path within its tolerance)."""
    if len(jax.devices()) != 1:
        pytest.skip("this process must have one device (it is the one-device baseline)")
    namespace: dict = {}
    exec(DEVICE_CODE, namespace)  # one device: here, sharing this process's compiled programs
    out = {1: namespace["device_run"](), 2: _run_on_host_devices(DEVICE_SCRIPT, 2)}
    assert out[1]["devices"] == [1, 1, 1] and out[2]["devices"] == [2, 2, 2]
    assert np.sum(np.array(out[1]["code"]) == CONVERGED) >= 20
    assert np.sum(np.array(out[1]["ricochet_code"]) == CONVERGED) >= 3
    for key in ("code", "vmap_code", "ricochet_code"):
        assert out[1][key] == out[2][key]
    # "map": round-off only (measured 0 and 2e-13); "vmap": within the batch's accuracy
    for key, code, tol in (
        ("params", "code", 1e-12),
        ("ricochet_params", "ricochet_code", 1e-12),
        ("vmap_params", "vmap_code", DEDUP_BATCH_TOL),
    ):
        ok = np.array(out[1][code]) == CONVERGED
        one, two = np.array(out[1][key])[ok], np.array(out[2][key])[ok]
        np.testing.assert_allclose(one, two, rtol=tol, atol=tol)


def test_worker_threads_give_the_same_results():
    """Two chunks at once on one device (the CPU default) = one after another."""
    model = jb.two_link()
    rates, _, _ = energy_phase_grid(model, 120, (4.0, 16.0))
    one = batch_newton(model, Gait("continuous"), rates, settings=SearchSettings(chunk=64))
    two = batch_newton(
        model, Gait("continuous"), rates, settings=SearchSettings(chunk=64, workers=2)
    )
    assert two.workers == 2
    np.testing.assert_array_equal(one.code, two.code)
    np.testing.assert_array_equal(one.params, two.params)
    with pytest.raises(ValueError, match="workers"):
        SearchSettings(workers=0).resolved_workers(jax.devices())


def test_device_choices_follow_the_devices_searched_on():
    dev = jax.devices("cpu")[0]
    assert SearchSettings().resolved_strategy("cpu") == "map"
    assert SearchSettings().resolved_strategy("gpu") == "vmap"
    from jaxbrach.infra.pool import cpu_cores

    assert SearchSettings().resolved_workers([dev]) == cpu_cores()  # one device: every core
    with pytest.raises(ValueError, match="distinct JAX devices"):
        batch_newton(jb.two_link(), Gait("continuous"), np.ones((2, 2)), devices=[dev, dev])


def test_vmap_strategy_gives_the_map_results():
    """The GPU default (whole chunk in lock-step) = the CPU default (one member at a time)."""
    model = jb.two_link()
    rates, _, _ = energy_phase_grid(model, 32, (4.0, 16.0))
    res = {
        k: batch_newton(
            model, Gait("continuous"), rates, settings=SearchSettings(chunk=16, strategy=k)
        )
        for k in ("map", "vmap")
    }
    assert res["vmap"].strategy == "vmap" and np.sum(res["map"].converged) >= 10
    np.testing.assert_array_equal(res["map"].code, res["vmap"].code)
    ok = res["map"].converged
    np.testing.assert_allclose(res["vmap"].params[ok], res["map"].params[ok], rtol=0, atol=1e-12)


def test_run_pool_yields_every_task_once_and_raises_errors():
    got = sorted(i for i, r in run_pool(lambda i: i * i, 9, 3) if r == i * i)
    assert got == list(range(9))

    def bad(i):
        if i == 4:
            raise RuntimeError("task 4 failed")
        return i

    with pytest.raises(RuntimeError, match="task 4"):
        list(run_pool(bad, 9, 2))

    def no_program():
        raise RuntimeError("compile failed")

    ran = []
    with pytest.raises(RuntimeError, match="compile failed"):
        list(run_pool(ran.append, 9, 2, prepare=no_program))
    assert ran == []  # no task starts without its program


def test_padded_chunk_is_one_shape_with_the_real_rows_first():
    rows = np.arange(14.0).reshape(7, 2)
    full, real = padded_chunk(rows, 0, 4)
    assert real == 4 and full.shape == (4, 2)
    np.testing.assert_array_equal(full, rows[:4])
    full[0, 0] = -1.0  # a copy: the caller may overwrite it
    assert rows[0, 0] == 0.0
    nan, real = padded_chunk(rows, 4, 4)
    assert real == 3 and nan.shape == (4, 2) and nan.dtype == rows.dtype
    np.testing.assert_array_equal(nan[:3], rows[4:])
    assert np.all(np.isnan(nan[3]))
    rep, real = padded_chunk(rows, 4, 5, fill=None)
    assert real == 3 and rep.shape == (5, 2)
    np.testing.assert_array_equal(rep[:3], rows[4:])
    np.testing.assert_array_equal(rep[3:], np.repeat(rows[-1:], 2, axis=0))


def test_dedup_blocks_do_not_change_the_groups(monkeypatch):
    """Rows are compared with the representatives DEDUP_BLOCK at a time: any block size
    gives the same representatives, labels and counts."""
    from jaxbrach.searcher import dedup

    rng = np.random.default_rng(0)
    base = rng.normal(size=(7, 3)) * 5
    x = base[rng.integers(0, 7, 50)] * (1 + 1e-9 * rng.normal(size=(50, 3)))
    x[::3] *= -1  # mirror images
    whole = deduplicate(x, tol=1e-6)
    assert dedup.DEDUP_BLOCK >= len(x) and len(whole[0]) == 7
    for block in (1, 4, 7):
        monkeypatch.setattr(dedup, "DEDUP_BLOCK", block)
        for a, b in zip(whole, deduplicate(x, tol=1e-6)):
            np.testing.assert_array_equal(a, b)


def test_progress_and_forward_are_separate_facts(small_search):
    """`progress` is a stride longer than FORWARD_MIN_STRIDE (m) either way, `forward` a
    stride that long towards +x (`motion`); every mirror pair is reported by its forward
    member, and each solution carries its descriptors and gibbon judgement."""
    from jaxbrach.searcher.classify import FORWARD_MIN_STRIDE, motion

    for length, progress, direction in [
        (None, False, "none"),
        (-0.5, True, "backward"),
        (0.0, False, "none"),
        (FORWARD_MIN_STRIDE, False, "none"),
        (1.001 * FORWARD_MIN_STRIDE, True, "forward"),
        (0.5, True, "forward"),
    ]:
        assert motion(length) == (progress, direction), length
    model, rates, _, _, res = small_search
    for s in res.solutions:
        assert s["progress"] == (abs(s["stride_length"]) > FORWARD_MIN_STRIDE)
        assert s["forward"] == (s["direction"] == "forward")
        assert s["forward"] == (s["stride_length"] > FORWARD_MIN_STRIDE)
        assert s["stride_length"] >= 0 or not s["progress"]  # the forward member
        # the stride map's located catch and the sampled reconstruction's assumed one
        assert s["descriptors"]["stride_length"] == pytest.approx(s["stride_length"], abs=1e-9)
        assert s["gibbon_like"] == (s["because"] == []) == (s["gibbon_score"] >= 0.5)
    assert any(s["forward"] for s in res.solutions)  # the published gait moves on
    published = min(res.solutions, key=lambda s: np.max(np.abs(s["rates"] - PUBLISHED_TWO_LINK)))
    assert published["gibbon_like"]  # the publication's Fig. 6 gait


def test_verification_warm_up_reports_its_failure(small_search):
    """A warm-up that fails says so (it only costs compile time later); one that works is
    silent."""
    from jaxbrach.searcher.run import warm_verification

    model, rates, *_ = small_search
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warm_verification(model, Gait("continuous"), rates, None)
        warm_verification(model, Gait("continuous"), rates[:0], None)  # nothing to warm
    with pytest.warns(RuntimeWarning, match="warming up the verification.*ValueError.*3"):
        warm_verification(model, Gait("continuous"), np.zeros((1, 3)), None)


def _sharded_structs():
    mesh = jax.sharding.Mesh(np.array(jax.devices()[:1]), ("x",))
    sharding = jax.sharding.NamedSharding(mesh, P())
    return {
        "a": jax.ShapeDtypeStruct((3,), np.float64, sharding=sharding, weak_type=True),
        "b": [jax.ShapeDtypeStruct((), np.int32, sharding=sharding)],
    }


def test_sharding_blind_checks_wrap_the_library_functions_and_are_scoped():
    """Inside the block the library functions are wrappers of themselves (`__wrapped__`)
    whose output differs from the original's in the sharding only; outside (and after a
    nested block) the library's own functions are back."""
    import equinox._ad
    import lineax._misc
    import lineax._solve
    import lineax._solver.misc

    from jaxbrach._compat.structure_checks import sharding_blind_structure_checks

    def fields(s):
        return (s.shape, s.dtype, s.weak_type, s.manual_axis_type, s.is_ref)

    places = [
        (equinox._ad, "_strip_weak_dtype"),
        (lineax._misc, "strip_weak_dtype"),
        (lineax._solver.misc, "strip_weak_dtype"),
        (lineax._solve, "strip_weak_dtype"),
    ]
    originals = [getattr(m, a) for m, a in places]
    tree = _sharded_structs()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the installed versions: no warning
        with sharding_blind_structure_checks():
            for (module, attr), original in zip(places, originals):
                patched = getattr(module, attr)
                assert patched is not original and patched.__wrapped__ is original
                ref, out = original(tree), patched(tree)
                assert jax.tree.structure(out) == jax.tree.structure(ref)
                for r, o in zip(jax.tree.leaves(ref), jax.tree.leaves(out)):
                    assert r.sharding is not None and o.sharding is None
                    assert fields(o) == fields(r)
            inner = [getattr(m, a) for m, a in places]
            with sharding_blind_structure_checks():  # nested: not wrapped twice
                assert [getattr(m, a) for m, a in places] == inner
            assert [getattr(m, a) for m, a in places] == inner
    for (module, attr), original in zip(places, originals):
        assert getattr(module, attr) is original
    assert lineax._solver.misc.strip_weak_dtype is lineax._misc.strip_weak_dtype


def test_sharding_blind_checks_warn_when_the_libraries_change(monkeypatch):
    """A function gone, or one that no longer returns ShapeDtypeStructs: a warning naming
    it and the versions, and that function is left alone (the other one is still wrapped)."""
    import equinox._ad
    import lineax._misc

    from jaxbrach._compat.structure_checks import sharding_blind_structure_checks

    original = equinox._ad._strip_weak_dtype
    monkeypatch.delattr(lineax._misc, "strip_weak_dtype")
    with pytest.warns(
        RuntimeWarning, match=r"lineax\._misc\.strip_weak_dtype does not exist.*lineax 0"
    ):
        with sharding_blind_structure_checks():
            assert equinox._ad._strip_weak_dtype.__wrapped__ is original
    assert equinox._ad._strip_weak_dtype is original
    monkeypatch.undo()

    def changed(tree):
        return jax.tree.map(lambda x: (x.shape, x.dtype), tree)

    monkeypatch.setattr(equinox._ad, "_strip_weak_dtype", changed)
    with pytest.warns(
        RuntimeWarning, match=r"_strip_weak_dtype no longer returns ShapeDtype.*equinox 0"
    ):
        with sharding_blind_structure_checks():
            assert equinox._ad._strip_weak_dtype is changed
    assert equinox._ad._strip_weak_dtype is changed


def test_cli_search_json(tmp_path, capsys):
    from jaxbrach.cli import main

    rc = main(
        [
            "search",
            "two-link",
            "--gait",
            "continuous",
            "--grid",
            "60",
            "--energy",
            "6,12",
            "--json",
            "--no-progress",
            "--chunk",
            "64",
            "--out",
            str(tmp_path),
        ]
    )
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert {"n_guesses", "n_converged", "elapsed_s", "solutions", "devices"} <= set(doc)
    assert doc["n_guesses"] == 60 and doc["devices"] >= 1
    for s in doc["solutions"]:
        assert {"rates", "residual", "crossing", "stride_length", "energy"} <= set(s)
    assert_picture(tmp_path / "map.png")
    assert_picture(tmp_path / "gallery.png")
    assert (tmp_path / "solution-1.json").exists()
    # bad input at the edge
    assert main(["search", "five-link", "--gait", "ricochet", "--release", "22.3"]) == 2
    assert "--box" in capsys.readouterr().err
    assert main(["search", "two-link", "--gait", "continuous", "--box", "1:2"]) == 2


def test_stored_program_gives_the_same_results_and_is_not_retraced(
    small_search, tmp_path, monkeypatch
):
    """With the compilation cache on, the chunk program is stored (jax.export) and a later
    process loads it instead of tracing: same codes and bit-identical roots either way."""
    import jax.monitoring

    from jaxbrach.infra import exported as _exported

    model, rates, *_ = small_search
    gait = Gait("continuous")
    monkeypatch.setattr(_exported, "exported_dir", lambda: tmp_path / "exported")
    monkeypatch.setattr(_exported, "_LOADED", {})
    traced = []

    def listen(event, duration, **kw):
        if event.endswith("jaxpr_trace_duration"):
            traced.append(kw.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        store = batch_newton(model, gait, rates, settings=SETTINGS)  # traces and stores
        files = list((tmp_path / "exported").glob("search-chunk-*.bin"))
        stored_traces = list(traced)
        monkeypatch.setattr(_exported, "_LOADED", {})  # as a new process: load the file
        traced.clear()
        load = batch_newton(model, gait, rates, settings=SETTINGS)
        load_traces = list(traced)
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    monkeypatch.setattr(_exported, "exported_dir", lambda: None)
    plain = batch_newton(model, gait, rates, settings=SETTINGS)  # traced as usual
    assert len(files) == 1
    assert "flat" in stored_traces and "flat" not in load_traces
    for r in (store, load):
        np.testing.assert_array_equal(r.code, plain.code)
        np.testing.assert_array_equal(r.params, plain.params)
        np.testing.assert_array_equal(r.residual, plain.residual)


def test_stored_program_failures_warn_and_fall_back(tmp_path, monkeypatch):
    """A damaged file, a program jax.export refuses, a folder that cannot be written: each
    says so (RuntimeWarning), and the program still runs (or is traced as usual)."""
    import jax.numpy as jnp

    from jaxbrach.infra import exported as _exported

    monkeypatch.setattr(_exported, "_LOADED", {})
    monkeypatch.setattr(_exported, "_UNEXPORTABLE", set())
    folder = tmp_path / "exported"
    monkeypatch.setattr(_exported, "exported_dir", lambda: folder)
    args = (jnp.arange(3.0),)

    def double(x):
        return 2 * x

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # storing and loading a sound file: no warning
        _exported.exported_program("double", double, args)
        (path,) = folder.glob("double-*.bin")
        _exported._LOADED.clear()
        _exported.exported_program("double", double, args)
    path.write_bytes(b"not a program")
    _exported._LOADED.clear()
    with pytest.warns(RuntimeWarning, match="cannot load the stored program"):
        stored = _exported.exported_program("double", double, args)
    np.testing.assert_array_equal(stored.lower(*args).compile()(*args), [0.0, 2.0, 4.0])
    assert jax.export.deserialize(bytearray(path.read_bytes()))  # stored again

    traced = []

    def refused(x):
        traced.append(1)
        raise TypeError("not exportable")

    with pytest.warns(RuntimeWarning, match="cannot export the program 'refused'.*TypeError"):
        assert _exported.exported_program("refused", refused, args) is None
    assert _exported.exported_program("refused", refused, args) is None  # not retried
    assert len(traced) == 1

    (tmp_path / "a-file").write_text("")
    monkeypatch.setattr(_exported, "exported_dir", lambda: tmp_path / "a-file" / "exported")
    with pytest.warns(RuntimeWarning, match="cannot store the program 'triple'"):
        stored = _exported.exported_program("triple", lambda x: 3 * x, args)
    np.testing.assert_array_equal(stored.lower(*args).compile()(*args), [0.0, 3.0, 6.0])


STORED_SHARDED_SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import numpy as np, jax, jax.monitoring, jaxbrach as jb
    from jaxbrach.infra import exported as _exported
    from jaxbrach.searcher import SearchSettings, batch_newton, energy_phase_grid
    from jaxbrach.gait.shooting import Gait
    folder = Path(sys.argv[1])
    _exported.exported_dir = lambda: folder
    rates, _, _ = energy_phase_grid(jb.two_link(), 40, (4.0, 16.0))
    traced = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: traced.append(kw.get("fun_name"))
        if event.endswith("jaxpr_trace_duration") else None)
    def run():
        traced.clear()
        r = batch_newton(jb.two_link(), Gait("continuous"), rates,
                         settings=SearchSettings(chunk=8))
        return {"devices": r.devices, "params": r.params.tolist(), "code": r.code.tolist(),
                "residual": r.residual.tolist(), "traced": "flat" in traced}
    store = run()  # traces and stores
    _exported._LOADED.clear()  # as a new process: load the file
    load = run()
    _exported.exported_dir = lambda: None
    plain = run()  # traced as usual
    files = [p.name for p in folder.glob("search-chunk-*.bin")]
    print(json.dumps({"store": store, "load": load, "plain": plain, "files": files}))
""")


def test_stored_sharded_program_gives_the_same_results(tmp_path):
    """Two host devices: the `shard_map` chunk program is stored and loaded like the
    one-device one, with bit-identical results."""
    out = _run_on_host_devices(STORED_SHARDED_SCRIPT, 2, str(tmp_path))
    assert len(out["files"]) == 1
    assert out["store"]["devices"] == 2
    assert out["store"]["traced"] and not out["load"]["traced"]
    for run in ("store", "load"):
        for key in ("code", "params", "residual"):  # NaN == NaN here
            np.testing.assert_array_equal(np.array(out[run][key]), np.array(out["plain"][key]))


def test_fixed_angle_ricochet_keeps_roots_whose_mirror_is_no_root():
    """A ricochet released at theta_1 = theta_rel: the mirror image of a root (rates negated)
    releases at -theta_rel, no root of the problem, so roots are not merged with (and not
    replaced by) their mirror images before the polish (they were: a root with rate 1 < 0
    was polished from its mirror and lost).  And the verification of docs/physics.md on the
    JAX stride map: the root with rate 1 < 0 (released, as the shooting problem releases it,
    where theta_1 rises through +theta_rel) swings its hand up into the ceiling before the
    gait's catch (its sampled symmetric motion rises above it), so the located catch hits
    at metres per second: it is reported, but as no valid gait."""
    guesses = np.array([[-2.64, 13.44], [-2.6, 13.5], [7.7, 7.55]])
    res = jb.search(jb.two_link(), "ricochet", guesses, release_deg=20.0)
    rates = np.array([s["rates"] for s in res.solutions])
    assert np.all(res.labels[res.batch.converged] >= 0)  # every converged guess reported
    back = int(np.argmin(np.max(np.abs(rates - [-2.6417, 13.4448]), axis=1)))
    assert np.max(np.abs(rates[back] - [-2.6417, 13.4448])) < 1e-3, rates
    gait = int(np.argmin(np.max(np.abs(rates - [7.726556, 7.550806]), axis=1)))
    assert np.max(np.abs(rates[gait] - [7.726556, 7.550806])) < 1e-5, rates
    assert res.solutions[gait]["verified"] and res.solutions[gait]["violations"] == []
    bad = res.solutions[back]
    assert not bad["verified"] and bad["catch_speed"] > 1.0  # m/s: a colliding catch
    assert bad["max_hand_height"] <= 1e-8  # the ceiling stops the hand: it is caught there
    assert any(v.startswith("catch speed") for v in bad["violations"]), bad["violations"]
    assert bad["descriptors"]["max_hand_height"] > 0.01  # the symmetric motion, sampled


def test_a_crossing_two_search_says_where_each_root_verified():
    """A continuous search at the 2nd zero of theta_1's rate: the two-link gait
    (-0.816173, 11.390544) verifies on the stride map; the root (-3.56058, -10.196), whose
    hand is at the ceiling at rest at the crossing-1 section (0.442 s) before its own
    (1.327 s), on its sampled reconstruction, and its entry says why."""
    from jaxbrach.searcher.run import search

    guesses = np.array([[-0.816173, 11.390544], [-3.56058, -10.196]])
    res = search(jb.two_link(), jb.Gait("continuous", crossing=2), guesses)
    by_rate = {round(s["rates"][1], 3): s for s in res.solutions}
    assert set(by_rate) == {11.391, -10.196}
    assert by_rate[11.391]["verified"] and by_rate[11.391]["verified_on"] == "stride map"
    other = by_rate[-10.196]
    assert other["verified"], other["violations"]
    assert other["verified_on"].startswith("crossing 2: the stride map follows the first")
    assert (
        "at the ceiling at rest at t = 0.442225 s, before the section at 1.32667 s"
        in (other["verified_on"])
    )


def test_deduplicator_takes_a_distance_of_its_own():
    """A formulation with other symmetries passes its distance: rows equal modulo 1 are one
    gait, each row goes to its nearest representative within tol, the rest are new."""
    from jaxbrach.searcher.dedup import Deduplicator

    def mod_one(x, reps):
        d = np.abs(x[:, None, :] - reps[None, :, :]) % 1.0
        return np.max(np.minimum(d, 1.0 - d), axis=-1)

    dd = Deduplicator(1e-6, distance=mod_one, key=lambda rows: rows)
    labels = dd.add([[0.25, 0.5], [1.25, -0.5], [0.25 + 1e-3, 0.5], [0.2500000001, 2.5]])
    assert labels.tolist() == [0, 0, 1, 0] and len(dd) == 2
    assert dd.add([[0.251, 0.5 + 2.0]]).tolist() == [1]  # the nearest, modulo 1
