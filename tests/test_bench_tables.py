"""benchmarks/tables.py: the tables of docs/benchmarks.md from the benchmark scripts' JSON.

Small synthetic documents shaped like each script's output go through the renderer; no
benchmark runs here."""

import importlib.util
import json
import os
from pathlib import Path

import pytest

TABLES = Path(__file__).resolve().parent.parent / "benchmarks" / "tables.py"
_spec = importlib.util.spec_from_file_location("bench_tables", TABLES)
tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tables)

MACHINE = {
    "platform": "Linux-6.1-x86_64-with-glibc2.36",
    "cpu_count": 2,
    "jax": "0.10.2",
    "jax_devices": ["cpu:0"],
}
DATE = "2026-12-24"


def rows(text: str) -> list[str]:
    """The table rows of rendered tables (headers and rules left out)."""
    lines = text.splitlines()
    header = {i for i, ln in enumerate(lines[:-1]) if lines[i + 1].startswith("|---")}
    return [ln for i, ln in enumerate(lines) if ln.startswith("| ") and i not in header]


def test_number_formats():
    assert tables.num(None) == tables.num(float("nan")) == tables.num(True) == "—"
    assert tables.num(0.0125, ".1f", 1e3) == "12.5"
    assert tables.num(7, "d") == "7"
    assert tables.tol(1e-7) == "1e-7" and tables.tol(1e-12) == "1e-12"
    assert tables.times(8.974) == "8.97×"
    assert tables.times(12.34) == "12.3×"
    assert tables.times(158.2) == "158×"
    assert tables.times(None) == "—"
    assert tables.ratio(3.0, 0.0) is None and tables.ratio(None, 2.0) is None


def test_machine_and_stamp():
    doc = {"machine": MACHINE}
    assert tables.machine(doc) == "a 2-core CPU (Linux, jax 0.10.2)"
    gpu = dict(MACHINE, cpu_count=16, jax_devices=["cuda:0"])
    assert (
        tables.machine({"machine": gpu})
        == "1 accelerator (cuda:0) and a 16-core CPU (Linux, jax 0.10.2)"
    )
    assert tables.machine({"machine": {"description": "the CI box"}}) == "the CI box"
    assert tables.machine({}) == "a machine the file does not describe"
    line = tables.stamp(doc, DATE, "python benchmarks/bench_solve.py")
    assert line == (
        "*Measured 2026-12-24 on a 2-core CPU (Linux, jax 0.10.2): "
        "`python benchmarks/bench_solve.py`.*"
    )


def test_file_date(tmp_path):
    path = tmp_path / "x.json"
    path.write_text("{}")
    os.utime(path, (1_800_000_000, 1_800_000_000))  # 2027-01-15 (UTC)
    assert tables.file_date({}, path) in ("2027-01-15", "2027-01-16")
    assert tables.file_date({"date": "2026-12-22"}, path) == "2026-12-22"


def solve_doc():
    return {
        "machine": MACHINE,
        "repeats": 5,
        "settings": {"rtol": 1e-12, "atol": 1e-12},
        "solves": [
            {
                "case": "two-link continuous",
                "jax": {
                    "first_call_s": 2.04,
                    "warm_s_median": 0.0125,
                    "compile_s": 2.0275,
                    "iterations": 6,
                },
                "scipy": {"solve_s_median": 0.25, "nfev": 10},
                "ratio_scipy_over_jax": 999.0,  # the table computes its own
                "root_max_abs_diff": 7.6e-12,
            },
            {"case": "five-link ricochet", "jax": {"warm_s_median": 0.05}, "scipy": {}},
        ],
        "processes": {
            "command": "solve five-link --gait ricochet --json",
            "startup": {
                "rounds": 5,
                "median_s": {
                    "solve_warm": 1.5,
                    "solve_cold": 21.0,
                    "help": 0.6,
                    "params": 0.14,
                    "scipy": 1.0,
                },
            },
        },
    }


def test_solve_and_process_tables():
    out = tables.render(solve_doc(), DATE)
    assert list(out) == ["solve", "process"]
    assert "medians of 5" in out["solve"] and "rtol = atol = 1e-12" in out["solve"]
    assert rows(out["solve"]) == [
        "| two-link continuous | 12.5 | 250.0 | 20.0× | 2.0 | 2.0 | 6 | 10 | 7.6e-12 |",
        "| five-link ricochet | 50.0 | — | — | — | — | — | — | — |",
    ]
    assert "Warm solve / scipy script: 1.50." in out["process"]
    assert rows(out["process"]) == [
        "| `jaxbrach solve`, warm cache | 1.50 | ≤ 2 | yes |",
        "| `jaxbrach solve`, cold cache | 21.00 |  |  |",
        "| `jaxbrach --help` | 0.60 | ≤ 0.5 | **no** |",
        "| `jaxbrach params MODEL` | 0.14 | ≤ 0.5 | yes |",
        "| the scipy script (the same solve, imports included) | 1.00 |  |  |",
    ]
    skipped = dict(solve_doc(), processes={"skipped": True})  # --skip-cli: no process table
    assert list(tables.render(skipped, DATE)) == ["solve"]


def test_search_tables():
    doc = {
        "machine": MACHINE,
        "args": {"big": False},
        "search": [
            {
                "model": "two-link",
                "n": 1000,
                "devices": 1,
                "workers": 2,
                "batch_compile_s": 3.456,
                "ms_per_guess_warm": 0.384,
                "roots_per_s": 1712.4,
                "n_converged": 700,
                "n_distinct": 3,
                "polish_s": 0.39,
                "search_s": 4.58,
                "peak_rss_mib": 812.6,
            },
        ],
        "second_call": {"n": 1000, "batch_compile_s": 0.0, "recompiled": False},
        "scipy": {
            "sample": 100,
            "grid_n": 1000,
            "settings": {"rtol": 1e-7},
            "s_per_guess_mean": 0.05,
            "n_converged_scipy": 83,
            "n_scipy_roots_in_jax_solutions": 80,
        },
        "cli": {"n": 4000, "repeats": 3, "cold": {"wall_s": 5.0}, "warm": {"error": "boom"}},
        "ratios": [
            {"n": 10000, "scipy_s": 500.0, "jax_process_s": 10.0, "jax_in_process_s": 2.5},
            {"n": 1000, "scipy_s": 50.0, "jax_process_s": None},
        ],
        "devices": [
            {
                "n": 4000,
                "runs": [
                    {
                        "jax_devices": 1,
                        "workers": 1,
                        "wall_s": 10.0,
                        "search_s": 9.0,
                        "batch_run_s": 4.0,
                        "ms_per_guess_warm": 1.0,
                    },
                    {
                        "jax_devices": 2,
                        "workers": 1,
                        "wall_s": 8.0,
                        "search_s": 7.0,
                        "batch_run_s": 2.0,
                        "ms_per_guess_warm": 0.5,
                    },
                ],
                "two_devices": {
                    "same_results": {"same_codes": True, "same_distinct_solutions": True}
                },
            }
        ],
    }
    out = tables.render(doc, DATE)
    assert list(out) == ["search", "search-scipy", "search-devices"]
    assert rows(out["search"]) == [
        "| two-link | 1000 | 1 × 2 | 3.46 | 0.38 | 1712 | 700 | 3 | 0.39 | 4.58 | 813 |"
    ]
    assert "reused its compiled program" in out["search"]
    assert (
        "rtol = atol = 1e-7" in out["search-scipy"] and "50.0 ms per guess" in out["search-scipy"]
    )
    assert rows(out["search-scipy"]) == [
        "| `jaxbrach search`, cold cache (median of 3) | 4000 | 5.0 | 200 | 40.0× |",
        "| a fresh process, no cache | 10000 | 10.0 | 500 | 50.0× |",
        "| in the benchmark's process (compiled) | 10000 | 2.5 | 500 | 200× |",
    ]
    assert rows(out["search-devices"]) == [
        "| 4000 | 1 × 1 | 10.0 | 9.0 | 1.00 | 1 (base) |  |  |",
        "| 4000 | 2 × 1 | 8.0 | 7.0 | 0.50 | 1.25× | 2.00× | yes |",
    ]
    in_process_only = {"machine": MACHINE, "search": doc["search"]}  # --skip-processes
    assert list(tables.render(in_process_only, DATE)) == ["search"]


def test_continue_table():
    doc = {
        "machine": MACHINE,
        "family": {
            "points": 12,
            "corrector_calls": 14,
            "ms_per_call": 10.0,
            "first_run_s": 25.04,
            "xla_compiles_first_run": 3,
            "xla_compiles_warm_run": 0,
        },
        "scipy_family": {"steps": 11, "converged": 11, "ms_per_step": 200.0},
        "ratio": 20.0,
        "cli": {
            "three->five cold": {"seconds": 61.2, "points": 30},
            "three->five warm": {"seconds": 20.06, "points": 30},
        },
    }
    (text,) = tables.render(doc, DATE).values()
    assert "(12 points)" in text
    assert rows(text) == [
        "| steps (corrector calls) | 14 | 11 (11 converged) |",
        "| ms per step, after compile | 10.0 | 200.0 |",
        "| first run, compile included (s) | 25.0 |  |",
        "| XLA compiles, first / warm run | 3 / 0 |  |",
        "| scipy / jaxbrach per step |  | 20.0× |",
        "| `jaxbrach homotopy`, three-link → five-link | 61.2 | 20.1 | 30 |",
    ]


def test_distributed_tables():
    same = {"same_codes": True, "same_converged": True, "same_gaits": True}
    doc = {
        "benchmark": "bench_distributed",
        "machine": {"cores": 2, "cpu_count": 2, "jax": "0.10.2"},
        "rows": [
            {
                "n": 20000,
                "repeats": 3,
                "one_wall_s": 20.0,
                "two_wall_s": 10.0,
                "target": 1.4,
                "one_search_s": 12.0,
                "two_search_s": 6.5,
                "n_distinct": 3,
                "same": same,
            },
            {"n": 100000, "repeats": 3, "error": "the coordinator did not answer"},
        ],
    }
    (text,) = tables.render(doc, DATE).values()
    assert "medians of 3" in text and "--repeats 3" in text
    assert rows(text) == [
        "| 20000 | 20.0 | 10.0 | 2.00× | ≥ 1.4× | 12.0 / 6.5 | 3 | yes |",
        "| 100000 | failed | — | — | — | — | — | — |",
    ]
    sim = {
        "benchmark": "bench_distributed --simulate",
        "machine": MACHINE,
        "rows": [
            {
                "grid": "6x6",
                "points": 36,
                "strides": 2,
                "one_wall_s": 30.0,
                "two_wall_s": 24.0,
                "one_cpu_s": 40.2,
                "two_cpu_s": 70.7,
                "same_map": False,
            }
        ],
    }
    out = tables.render(sim, DATE)
    assert list(out) == ["distributed-simulate"]
    assert rows(out["distributed-simulate"]) == [
        "| 6x6 | 2 | 30.0 | 24.0 | 1.25× | 40 / 71 | **no** |"
    ]


def test_study_table():
    def points(found, gibbon):
        return [
            {"rates": [1.0, 2.0] if k < found else None, "gibbon_like": k < gibbon}
            for k in range(6)
        ]

    doc = {
        "model": "two-link",
        "axes": [
            {"name": "arm.mass", "values": [0.25, 0.5, 1.0]},
            {"name": "arm.com", "values": [0.122, 0.488]},
        ],
        "outcome": [[0, 0, 1], [2, 0, 0]],
        "seeds": [
            {"label": "fig6 continuous", "points": points(4, 3)},
            {"label": "ricochet 20 deg", "points": points(6, 6)},
        ],
        "seconds": {"solve": 40.0, "judge": 9.96, "total": 50.0},
        "row_calls": 8,
    }
    (text,) = tables.render(doc, DATE).values()
    assert "3 × 2 points (arm.mass 0.25–1, arm.com 0.122–0.488)" in text
    assert "judge 10.0 s" in text and "8 row calls" in text
    assert "machine the file does not describe" in text and "--n 3" in text
    assert rows(text) == [
        "| fig6 continuous | 4 | 3 | 1 | 2 |",
        "| ricochet 20 deg | 6 | 6 | 0 | 0 |",
        "| the best of the seeds | 5 | 4 | 1 | 1 |",
    ]


def test_asymmetric_table():
    table = {
        "guesses": 300,
        "converged": 96,
        "distinct": 3,
        "symmetric": 3,
        "asymmetric": 0,
        "verified": 3,
        "degenerate": 3,
    }
    doc = {
        "seeds": [],
        "elapsed_s": 412.4,
        "searches": {"three-link continuous": {"table": table, "elapsed_s": 101.6}},
    }
    (text,) = tables.render(doc, DATE).values()
    assert "Total 412 s." in text and "--guesses 300" in text
    assert rows(text) == ["| three-link continuous | 300 | 96 | 3 | 3 | 0 | 3 | 3 | 102 |"]


def test_compile_table():
    row = {
        "model": "two-link", "program": "stride-map", "command": "jaxbrach solve two-link ...",
        "hlo_instructions": 12870, "stablehlo_ops": 9492, "trace_s": 3.791, "lower_s": 1.16,
        "compile_s": 10.634, "run_ms": 6.84,
    }  # fmt: skip
    failed = {"model": "five-link", "program": "corrector", "error": "RuntimeError: x"}
    doc = {"kind": "compile", "machine": MACHINE, "date": DATE, "repeats": 3}
    (text,) = tables.render(doc | {"rows": [row, failed]}, DATE).values()
    assert "median of 3 calls" in text
    assert "`python benchmarks/bench_compile.py --programs stride-map corrector`" in text
    assert rows(text) == [
        "| two-link | stride map | `jaxbrach solve two-link ...` | 12870 | 9492 | 3.79 | 1.16 "
        "| 10.63 | 6.8 |",
        "| five-link | continuation step | — | failed | — | — | — | — | — |",
    ]
    assert tables.render(doc | {"rows": []}, DATE) == {}  # no rows: the page's table stays


def test_simulate_table():
    row = {"gait": "two-link continuous", "points": 64, "strides": 3, "same_outcomes": True,
           "max_energy_end_diff": 3.4e-10, "vmap_over_map": 2.1,
           "map": {"first_s": 1.5, "warm_s": 1.0, "ms_per_point": 15.63},
           "vmap": {"first_s": 40.0, "warm_s": 2.1, "ms_per_point": 32.81}}  # fmt: skip
    doc = {"benchmark": "bench_simulate", "machine": MACHINE, "strides": 3, "repeats": 2}
    (text,) = tables.render(doc | {"rows": [row]}, DATE).values()
    assert "3 strides" in text and "median of 2 calls" in text
    assert "`python benchmarks/bench_simulate.py`" in text
    assert rows(text) == [
        "| two-link continuous | 64 | map | 1.50 | 1.00 | 15.6 |  |  |  |",
        "|  |  | vmap | 40.00 | 2.10 | 32.8 | 2.10× | yes | 3.4e-10 |",
    ]


def test_unknown_json_is_refused():
    with pytest.raises(ValueError, match="not the JSON of a benchmark script"):
        tables.kind({"hello": 1})


PAGE = """# Benchmarks

<!-- bench:solve -->
old solve table
<!-- /bench:solve -->

text between

<!-- bench:process -->
old process table
<!-- /bench:process -->
"""


def test_update_replaces_only_the_tables_given():
    new = tables.update(PAGE, {"solve": "new\ntable"})
    assert tables.current(new, "solve") == "new\ntable\n"
    assert tables.current(new, "process") == "old process table\n"
    assert "text between" in new and new.startswith("# Benchmarks")
    assert tables.update(new, {"solve": "new\ntable"}) == new
    with pytest.raises(KeyError):
        tables.update(PAGE, {"continue": "x"})


def test_check_and_update_on_files(tmp_path, capsys):
    page, data = tmp_path / "benchmarks.md", tmp_path / "bench_solve.json"
    page.write_text(PAGE)
    data.write_text(json.dumps(dict(solve_doc(), date=DATE)))
    assert tables.main(["--check", str(page), str(data)]) == 1
    assert "old solve table" in capsys.readouterr().out  # the diff
    assert tables.main(["--update", str(page), str(data)]) == 0
    assert tables.main(["--check", str(page), str(data)]) == 0
    text = page.read_text()
    assert "| two-link continuous | 12.5 | 250.0 | 20.0× |" in text
    assert "*Measured 2026-12-24 on a 2-core CPU" in text
    (tmp_path / "other.md").write_text("# no markers\n")
    assert tables.main(["--check", str(tmp_path / "other.md"), str(data)]) == 2
