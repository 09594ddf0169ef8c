"""The command line: the JSON keys of docs/json.md, exit codes, one-line errors."""

import json
import subprocess
import sys

import pytest

from jaxbrach.cli import main
from jaxbrach.reproduce.published import published_rates

from .pictures import assert_picture
from .test_params import EXPECTED_LINKS, PUBLISHED


def run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("name", list(EXPECTED_LINKS))
def test_params_json(name, capsys):
    rc, out, _ = run(["params", name, "--json"], capsys)
    assert rc == 0
    doc = json.loads(out)
    assert doc["model"] == name and set(doc) >= {"model", "total_mass", "links"}
    for link, key in zip(doc["links"], EXPECTED_LINKS[name]):
        assert set(link) >= {"name", "length", "mass", "com", "inertia"}
        got = (link["length"], link["mass"], link["com"], link["inertia"])
        assert got == pytest.approx(PUBLISHED[key], rel=1e-14)
    assert doc["total_mass"] == pytest.approx(sum(lk["mass"] for lk in doc["links"]), rel=1e-14)


@pytest.mark.parametrize(
    "name, sets",
    [(n, None) for n in EXPECTED_LINKS] + [("two-link", {"arm.mass": 1.3, "g": 9.0})],
)
def test_params_table_is_the_models_to_the_bit(name, sets):
    """`jaxbrach params` computes its table without jax (`model.table`): the `Chain`'s
    numbers exactly, for every embedded model and with parameters replaced."""
    from jaxbrach import get_model
    from jaxbrach.model.table import link_table

    m = get_model(name, sets)
    links = [
        {"name": nm, "length": float(m.lengths[i]), "mass": float(m.masses[i]),
         "com": float(m.coms[i]), "inertia": float(m.inertias[i])}
        for i, nm in enumerate(m.link_names)
    ]  # fmt: skip
    want = {"model": m.name, "total_mass": float(m.total_mass), "links": links}
    if float(m.shoulder_mass):
        want["shoulder_mass"] = float(m.shoulder_mass)
    want["parameters"] = m.parameters()
    assert json.dumps(link_table(name, sets)) == json.dumps(want)


def test_params_does_not_import_jax():
    code = (
        "import sys, io, contextlib\n"
        "from jaxbrach.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    rc = main(['params', 'five-link', '--set', 'torso.mass=3'])\n"
        "print(rc, 'jax' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["0", "False"], out.stderr[-2000:]


def test_params_table_readable(capsys):
    rc, out, _ = run(["params", "three-link"], capsys)
    assert rc == 0 and "torso" in out and "{" not in out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["params", "six-link"], "known models: point-mass"),
        (["solve", "six-link", "--gait", "ricochet", "--guess", "1"], "known models"),
        (["solve", "two-link", "--gait", "hop", "--guess", "1,2"], "invalid choice"),
        (["solve", "two-link", "--gait", "continuous", "--guess", "1,2,3"], "needs 2 rates"),
        (["solve", "two-link", "--gait", "continuous", "--guess", "1,nan"], "finite"),
        (["solve", "two-link", "--gait", "continuous", "--guess", "1,x"], "comma-separated"),
        (["solve", "three-link", "--gait", "ricochet", "--guess", "1,2,3"], "needs --release"),
        (
            ["solve", "three-link", "--gait", "ricochet", "--guess", "1,2,3", "--release", "190"],
            "(0, 180)",
        ),
        (
            ["solve", "three-link", "--gait", "ricochet", "--guess", "1,2,3", "--release", "-5"],
            "(0, 180)",
        ),
        (
            ["solve", "two-link", "--gait", "continuous", "--guess", "1,2", "--crossing", "0"],
            ">= 1",
        ),
        (["solve", "rigid-body", "--gait", "continuous", "--guess", "9,-9"], "fix 1 more"),
        (
            ["solve", "two-link", "--gait", "continuous", "--guess", "1,2", "--fix-rate", "5=1"],
            "out of range",
        ),
        (["plot", "/nonexistent.json", "--out", "x.png"], "no such solution file"),
        (["solve", "two-link"], "required"),
        (
            ["solve", "two-link", "--gait", "continuous", "--guess", "1,2", "--strides", "0"],
            "--strides",
        ),
        (["reproduce", "--strides", "0"], "--strides"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, words, capsys):
    rc, out, err = run(argv, capsys)
    assert rc == 2
    assert words in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert out == ""


def test_solve_json_keys_and_save(tmp_path, capsys):
    f = tmp_path / "two.json"
    rc, out, _ = run(
        [
            "solve",
            "two-link",
            "--gait",
            "continuous",
            "--guess",
            "1.55,11.7",
            "--json",
            "--save",
            str(f),
        ],
        capsys,
    )
    assert rc == 0
    doc = json.loads(out)
    keys = {
        "model",
        "gait",
        "release_deg",
        "crossing",
        "rates",
        "converged",
        "result",
        "residual",
        "iterations",
        "section_time",
        "stride_period",
        "stride_length",
        "energy",
        "energy_drift",
        "catch_speed",
        "periodicity_error",
    }
    assert keys <= set(doc)
    assert doc["converged"] and doc["residual"] < 1e-10 and doc["release_deg"] is None
    assert doc["rates"] == pytest.approx(list(published_rates("two-link", "continuous")), abs=1e-10)
    assert doc["stride_period"] == pytest.approx(2 * doc["section_time"], rel=1e-12)
    saved = json.loads(f.read_text())
    assert saved["rates"] == doc["rates"] and saved["model_params"]["parameters"]["arm.mass"]
    # the solution file rebuilds the gait: plot and animate from it
    png, gif = tmp_path / "two.png", tmp_path / "two.gif"
    assert run(["plot", str(f), "--out", str(png)], capsys)[0] == 0
    assert_picture(png)
    assert_picture(tmp_path / "two-hand.png")
    assert (
        run(["animate", str(f), "--out", str(gif), "--strides", "1", "--fps", "10"], capsys)[0] == 0
    )
    assert gif.stat().st_size > 10_000
    assert run(["animate", str(f), "--out", str(tmp_path / "x.avi")], capsys)[0] == 2


def test_not_converged_exits_1(capsys):
    # a single Newton step cannot converge from a rough guess at the 2nd crossing from rest
    rc, out, _ = run(
        [
            "solve",
            "three-link",
            "--gait",
            "ricochet",
            "--release",
            "60",
            "--guess",
            "0.5,0.5,0.5",
            "--json",
        ],
        capsys,
    )
    assert rc == 1
    doc = json.loads(out)
    assert doc["converged"] is False and "release angle" in doc["result"]
    assert doc["energy_drift"] is None


def test_release_in_radians_by_mistake_is_said_in_the_flags_words(capsys):
    """`--release 0.35` (radians given to a degrees flag): one warning line naming
    `--release`, not the library's `release_deg` warning with a source line."""
    import warnings

    argv = ["solve", "three-link", "--gait", "ricochet", "--release", "0.35"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc, _, err = run([*argv, "--guess", "9.99,3.5,-6.92", "--json"], capsys)
    assert rc == 1  # no release at 0.35 degrees
    hints = [ln for ln in err.splitlines() if "radians" in ln]
    assert hints == [
        "jaxbrach: warning: --release 0.35 is below 2 degrees: is it in radians? "
        "(0.35 rad = 20.05 degrees; --release takes degrees)"
    ]
    assert not [w for w in caught if "radians" in str(w.message)]


def test_family_legend_says_what_its_number_means():
    from jaxbrach.cli.solve import _family_words

    assert _family_words(0) == "0-dimensional (an isolated gait)"
    assert _family_words(1) == "1-dimensional (a one-parameter family of gaits)"
    assert _family_words(2) == "2-dimensional (a 2-parameter family of gaits)"


def test_negative_guess_and_console_script():
    exe = [sys.executable, "-m", "jaxbrach.cli"]
    p = subprocess.run(
        exe
        + [
            "solve",
            "rigid-body",
            "--gait",
            "continuous",
            "--guess",
            "9,-8.9",
            "--fix-rate",
            "1=9",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)  # exactly one JSON object on stdout
    assert doc["rates"][1] == pytest.approx(
        published_rates("rigid-body", "continuous")[1], abs=1e-10
    )


def test_help_names_the_models_and_gaits_there_are():
    """The help text's literal names (kept light: no diffrax import) are the real ones."""
    from jaxbrach import MODELS
    from jaxbrach.cli.names import CLUSTER_TIMEOUT_S, GAIT_NAMES, MODEL_NAMES
    from jaxbrach.distributed.join import DEFAULT_TIMEOUT_S
    from jaxbrach.gait.gaits import GAITS

    assert MODEL_NAMES == tuple(MODELS) and GAIT_NAMES == GAITS
    assert CLUSTER_TIMEOUT_S == DEFAULT_TIMEOUT_S
    from jaxbrach.cli.names import GRID_CHUNK as HELP_GRID_CHUNK
    from jaxbrach.stride.simulation import GRID_CHUNK

    assert HELP_GRID_CHUNK == GRID_CHUNK


def test_the_solve_summary_says_how_far_a_diverging_gait_verified():
    """`jaxbrach solve`'s verdict for a gait whose later stride diverged: the strides it
    verified over (singular for one), the stride that failed and the growth."""
    from jaxbrach.cli.solve import _verified_line

    div = {"stride": 2, "what": "periodicity error 2.5e-05 (allowed 1e-06)",
           "growth_per_stride": 2.84e4}  # fmt: skip
    line = _verified_line({"verified": True, "verified_strides": 1, "divergence": div})
    assert line.startswith(
        "yes (the checks of docs/physics.md, over 1 stride); then stride 2 failed"
    )
    assert "x2.84e+04 per stride" in line
    two = _verified_line({"verified": True, "verified_strides": 2, "divergence": div})
    assert "over 2 strides)" in two
    assert _verified_line({"verified": False, "violations": ["a", "b"]}) == "NO: a; b"
