"""Bad input, every command: exit 2, one line on stderr that says what is wrong, no
traceback, nothing on stdout and no file written (issue 14's corpus)."""

import json
import os
import subprocess
import sys

import pytest

from jaxbrach.cli import main
from jaxbrach.reproduce.published import published_rates

TWO_PARAMS = {  # a two-link model's model_params (files.solution.chain_to_dict)
    "name": "two-link",
    "structure": {"arm_parts": ["arm"], "arm_labels": ["arm"], "massless": [False],
                  "torso_part": None, "torso_label": None, "shoulder_param": "shoulder.mass",
                  "shoulder_in_arms": True, "compliant_joint": None, "compliance_param": None},
    "joint_names": ["hand"],
    "parameters": {"arm.length": 0.61, "arm.mass": 0.8325220532012952,
                   "arm.com": 0.2361698113207547, "arm.inertia": 0.019968774039753907,
                   "shoulder.mass": 4.501509573512475, "g": 9.81},
}  # fmt: skip
GOOD = {
    "format": "jaxbrach-solution/2",
    "model": "two-link",
    "gait": "continuous",
    "crossing": 1,
    "rates": list(published_rates("two-link", "continuous")),
    "release_deg": None,
    "converged": True,
}
FILES = {
    "good": json.dumps(GOOD),
    "notjson": "hello",
    "trunc": json.dumps(GOOD)[:40],
    "list": "[1, 2]",
    "norates": json.dumps({k: v for k, v in GOOD.items() if k != "rates"}),
    "nanrates": json.dumps({**GOOD, "rates": [1.5, None]}),
    "threerates": json.dumps({**GOOD, "rates": [1.5, 2, 3]}),
    "unknownmodel": json.dumps({**GOOD, "model": "six-link"}),
    "ric_ok": json.dumps(
        {
            **GOOD,
            "model": "three-link",
            "gait": "ricochet",
            "release_deg": 20.0,
            "rates": list(published_rates("three-link", "ricochet")),
        }
    ),
    "ric_norel": json.dumps(
        {**GOOD, "model": "three-link", "gait": "ricochet", "rates": [9.99, 3.5, -6.92]}
    ),
    "notbranch": json.dumps({"a": 1}),
    "future": json.dumps({**GOOD, "format": "jaxbrach-solution/9"}),
    "afile": "x",
    "nongait": json.dumps({**GOOD, "rates": [1.6, 11.7]}),  # hand-edited: no gait
    "unconverged": json.dumps({**GOOD, "converged": False, "residual": 0.3}),
    "latin": b"\xff\xfe{}",  # not UTF-8
    "deep": "[" * 200_000 + "]" * 200_000,  # nested past Python's recursion limit
    "contradicts": json.dumps({**GOOD, "model": "five-link", "model_params": TWO_PARAMS}),
    "crossing0": json.dumps({**GOOD, "crossing": 0}),  # was read as crossing 1
    "relcont": json.dumps({**GOOD, "release_deg": 20.0}),  # a continuous gait released?
}

SOLVE2 = ["solve", "two-link", "--gait", "continuous", "--guess"]
SEARCH2 = ["search", "two-link", "--gait", "continuous"]
SEARCH3 = ["search", "three-link", "--gait", "ricochet"]
# (argv with {name} for the files above, words the message must contain)
CASES = [
    (["params", "six-link"], "known models"),
    (["params", "two-link", "--set", "arm.mass"], "NAME=VALUE"),
    (["params", "two-link", "--set", "arm.mas=1"], "no parameter 'arm.mas'"),
    (["params", "two-link", "--set", "arm.mass=nan"], "finite"),
    (["params", "two-link", "--set", "arm.mass=-1"], "arm.mass"),
    (["params", "two-link", "--set", "arm.mass=1", "--set", " arm.mass=2"], "given twice"),
    ([*SOLVE2, "1,2", "--release", "20"], "ricochet only"),
    ([*SOLVE2, "1,2", "--sensitivity", "arm.mas"], "arm.mas"),
    ([*SOLVE2, "1,2", "--save", "{afile}/x.json"], "is a file, not a folder"),
    ([*SOLVE2, "1,2", "--save", "{dir}"], "is a folder"),
    ([*SOLVE2, "inf,2"], "finite"),
    ([*SOLVE2, "1.55,,11.7"], "field 2 of '1.55,,11.7' is empty"),  # not dropped
    ([*SOLVE2, "1.55,11.7,"], "field 3"),
    ([*SOLVE2, " "], "--guess is empty"),
    ([*SEARCH2, "--energy", "1,,5"], "--energy: field 2"),
    ([*SEARCH2, "--grid", "0"], "--grid"),
    ([*SEARCH2, "--grid", "-5"], "--grid"),
    ([*SEARCH2, "--grid", "1000000000000"], "GB"),
    ([*SEARCH2, "--energy", "5,1"], "LO < HI"),
    ([*SEARCH2, "--energy", "5"], "LO,HI"),
    ([*SEARCH2, "--energy", "-1,5"], "0 < LO"),
    ([*SEARCH3, "--release", "20", "--box", "8:12,2:5"], "3 LO:HI pairs"),
    ([*SEARCH3, "--release", "20", "--box", "12:8,2:5,-9:-5"], "LO < HI"),
    ([*SEARCH3, "--box", "8:12,2:5,-9:-5"], "--release"),
    ([*SEARCH2, "--release", "20"], "ricochet only"),
    ([*SEARCH2, "--crossing", "0"], "--crossing"),
    ([*SEARCH2, "--chunk", "0"], "--chunk"),
    ([*SEARCH2, "--grid", "100", "--out", "{afile}/d"], "is a file, not a folder"),
    (["continue", "{missing}", "--param", "g", "--to", "5"], "no such"),
    (["continue", "{notjson}", "--param", "g", "--to", "5"], "not JSON"),
    (["continue", "{good}", "--param", "torso.mas", "--to", "5"], "unknown parameter"),
    (["continue", "{good}", "--param", "g", "--to", "nan"], "finite"),
    (["continue", "{good}", "--param", "g", "--to", "5", "--ds", "0"], "--ds"),
    (["continue", "{good}", "--param", "g", "--to", "5", "--max-points", "0"], "max-points"),
    (["continue", "{good}", "--param", "g", "--to", "5", "--method", "foo"], "invalid choice"),
    (["continue", "{good}", "--param", "g", "--to", "5", "--out", "{afile}"], "not a folder"),
    (["homotopy", "{good}", "--to", "six-link"], "six-link"),
    (["homotopy", "{good}", "--to", "two-link"], "two-link"),
    (["homotopy", "{missing}", "--to", "three-link"], "no such"),
    (["stability", "{missing}"], "no such"),
    (["stability", "{list}"], "solution"),
    (["stability", "--along", "{notbranch}"], "branch"),
    (["stability"], "FILE"),
    (["simulate", "{good}", "--perturb", "energy=abc"], "energy"),
    (["simulate", "{good}", "--perturb", "energy=-2"], "energy"),
    (["simulate", "{good}", "--perturb", "rate=9:0.1"], "rate"),
    (["simulate", "{good}", "--perturb", "spin=1"], "energy="),
    (["simulate", "{good}", "--grid", "energy=0:1:0"], "grid"),
    (["simulate", "{good}", "--strides", "-1"], "--strides"),
    (["simulate", "{trunc}"], "not JSON"),
    (["simulate", "{nanrates}"], "field 'rates'"),
    (["simulate", "{threerates}"], "field 'rates'"),
    (["simulate", "{norates}"], "solution"),
    (["simulate", "{unknownmodel}"], "six-link"),
    (["simulate", "{ric_norel}"], "field 'release_deg'"),
    (["simulate", "{future}"], "newer jaxbrach"),
    (["stability", "{nanrates}"], "field 'rates'"),
    (["plot", "{good}", "--out", "{dir}/x.txt"], ".png"),
    (["plot", "{missing}", "--out", "{dir}/x.png"], "no such"),
    (["animate", "{good}", "--out", "{dir}/x.png"], ".gif"),
    (["reproduce", "--out", "{afile}/sub"], "is a file, not a folder"),
    (["devices", "--bogus"], "unrecognized"),
    (["simulate", "{dir}"], "is a folder, not a solution file"),
    (["simulate", "{nongait}"], "not a gait of the two-link model (continuous)"),
    (["simulate", "{nongait}", "--grid", "energy=0:1e-3:2"], "or give --start-anyway"),
    (["simulate", "{unconverged}"], "its solve did not converge (residual 0.3)"),
    (["stability", "{nongait}"], "not a gait of the two-link model"),
    (["plot", "{nongait}", "--out", "{dir}/x.png"], "its symmetry residual is"),
    (["animate", "{nongait}", "--out", "{dir}/x.gif"], "solve it first (jaxbrach solve"),
    (["plot", "{dir}", "--out", "{dir}/x.png"], "is a folder, not a solution file"),
    (["stability", "--along", "{dir}"], "is a folder, not a branch file"),
    (["stability", "{afile}/x.json"], "a file stands where a folder is"),
    (["simulate", "{latin}"], "not UTF-8 text"),
    (["stability", "{deep}"], "nested too deeply"),
    (["continue", "{latin}", "--param", "g", "--to", "5"], "not UTF-8 text"),
    (["continue", "{good}", "--param", "release", "--to", "200"], "--to must be in (0, 180) deg"),
    (["continue", "{unconverged}", "--param", "g", "--to", "5"], "did not converge (residual 0."),
    (["plot", "{contradicts}", "--out", "{dir}/x.png"], "field 'model' is 'five-link', but"),
    (["simulate", "{crossing0}"], "field 'crossing' must be a whole number >= 1, got 0"),
    (["stability", "{relcont}"], "field 'release_deg' is 20.0 in a continuous gait"),
    # refused already; kept refused (issue 30, item 10)
    (["simulate", "{good}", "--grid", "energy=0:1e-3:2", "--strategy", "pmap"], "invalid choice"),
    (["simulate", "{good}", "--grid", "energy=0:1e-3:2", "--batch", "0"], "--batch must be >= 1"),
    ([*SEARCH2, "--grid", "10", "--strategy", "x"], "invalid choice: 'x'"),
    ([*SEARCH2, "--grid", "10", "--chunk", "0"], "--chunk and --workers must be >= 1"),
    ([*SEARCH2, "--grid", "10", "--workers", "0"], "--chunk and --workers must be >= 1"),
    ([*SEARCH2, "--grid", "10", "--energy", "0,5"], "0 < LO < HI"),
    ([*SOLVE2, "1,2", "--set", "g=0"], "parameter g must be > 0"),
    ([*SOLVE2, "1,2", "--fix-rate", "3=1"], "--fix-rate index 3 out of range"),
    ([*SOLVE2, "1,2", "--crossing", "0"], "--crossing must be >= 1"),
    (["solve", "two-link", "--gait", "ricochet", "--release", "nan", "--guess", "1,2"], "(0, 180)"),
    (["solve", "five-link", "--gait", "continuous", "--guess", "1,2"], "needs 5 rates in --guess"),
    (["params", "two-link", "--set", "arm.mass=1e400"], "the value must be finite"),
    (["continue", "{good}", "--param", "rate:0", "--to", "1"], "unknown parameter 'rate:0'"),
    (["continue", "{good}", "--param", "g", "--to", "nan"], "error: --to must be a finite num"),
    (["homotopy", "{ric_ok}", "--to", "five-link", "--via-release", "20"], "--via-release applies"),
    (["continue", "{good}", "--param", "g", "--to", "5", "--method", "secant"], "invalid choice"),
    (["homotopy", "{good}", "--to", "seven-link"], "no homotopy from two-link to seven-link"),
    (["homotopy", "{good}", "--to", "two-link"], "no homotopy from two-link to two-link"),
    (["simulate", "{good}", "--strides", "1.5"], "invalid int value: '1.5'"),
    (["simulate", "{good}", "--perturb", "rate=0:0.1"], "rate index 0 out of range"),
    (["reproduce", "--only", "six-link"], "no published gait of 'six-link'"),
    (["animate", "{good}", "--out", "{dir}/x.png"], "--out must end in .gif or .mp4"),
    (["plot", "{good}"], "the following arguments are required: --out"),
    (["homotopy", "{unconverged}", "--to", "three-link"], "solve it first (jaxbrach solve"),
    (["homotopy", "{good}", "--to", "three-link", "--release", "200"], "--release must be in"),
    (["homotopy", "{good}", "--to", "three-link", "--via-release", "0"], "--via-release must"),
]


def test_radians_for_a_degrees_flag_are_said_in_the_flags_words(files, capsys):
    """`continue --param release --to 1.05`: the warning names --to (the library's, which
    names its argument, is silenced), before the continuation starts (here refused for
    its --max-points)."""
    argv = ["continue", files["good"], "--param", "release", "--to", "1.05", "--max-points", "1"]
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 2, err
    assert err[0] == (
        "jaxbrach: warning: --to 1.05 is below 2 degrees: is it in radians? (1.05 rad = 60.16 "
        "degrees; --to takes degrees)"
    )
    assert "--max-points must be >= 2" in err[1]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    out = {"dir": str(d), "missing": str(d / "missing.json")}
    for name, text in FILES.items():
        path = d / (f"{name}.json" if name != "afile" else name)
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        out[name] = str(path)
    return out


@pytest.mark.parametrize("argv, words", CASES, ids=[" ".join(a[:4]) for a, _ in CASES])
def test_bad_input_exits_2_with_one_line(argv, words, files, capsys):
    before = sorted(os.listdir(files["dir"]))
    rc = main([a.format(**files) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert words in err, err
    assert out == ""
    assert sorted(os.listdir(files["dir"])) == before  # nothing written


def test_a_missing_input_file_is_refused_before_jax_starts(tmp_path):
    """A missing or folder FILE is refused by the command line before it imports JAX (0.2 s
    instead of 2.4 s: the check needs no JAX)."""
    code = (
        "import sys; from jaxbrach.cli.main import main; "
        f"rc = [main(['stability', {str(tmp_path / 'missing.json')!r}]), "
        f"main(['simulate', {str(tmp_path)!r}])]; print(rc, 'jax' in sys.modules)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.split() == ["[2,", "2]", "False"], p.stdout + p.stderr
    assert "no such solution file" in p.stderr and "is a folder, not a solution file" in p.stderr
