"""The public API: `jaxbrach.__all__`, the lazy `_EXPORTS` and the TYPE_CHECKING imports agree,
every name resolves and is documented, and `import jaxbrach` stays light."""

import ast
import importlib
import inspect
import json
import os
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import jaxbrach as jb

INIT = Path(jb.__file__)

# Public functions without a docstring today (jaxbrach/model/builders.py); no new ones may
# appear.  Remove a name here once it has its docstring.
KNOWN_UNDOCUMENTED: set[str] = set()


def _target(name: str) -> tuple[str, str]:
    """(absolute module, attribute) that the public `name` is loaded from."""
    module, _, attribute = jb._EXPORTS[name].partition(":")
    return f"jaxbrach.{module}", attribute or name


def _run(script: str) -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _type_checking_imports() -> dict[str, str]:
    """name -> "module" or "module:attribute" (the `_EXPORTS` form) of every import under
    `if TYPE_CHECKING:` in jaxbrach/__init__.py."""
    tree = ast.parse(INIT.read_text())
    blocks = [
        node
        for node in tree.body
        if isinstance(node, ast.If)
        and isinstance(node.test, ast.Name)
        and node.test.id == "TYPE_CHECKING"
    ]
    assert len(blocks) == 1, "one `if TYPE_CHECKING:` block at module level"
    out: dict[str, str] = {}
    for node in blocks[0].body:
        assert isinstance(node, ast.ImportFrom) and node.level == 1, ast.dump(node)
        for alias in node.names:
            assert alias.asname is not None, f"write `{alias.name} as {alias.name}` (re-export)"
            assert alias.asname not in out, f"{alias.asname} imported twice"
            renamed = "" if alias.asname == alias.name else f":{alias.name}"
            out[alias.asname] = f"{node.module}{renamed}"
    return out


def test_type_checking_imports_are_the_exports():
    assert _type_checking_imports() == jb._EXPORTS


def test_all_and_dir_are_the_exports():
    assert jb.__all__ == sorted(jb._EXPORTS)
    listed = dir(jb)
    assert listed == sorted(set(listed))
    assert set(jb.__all__) <= set(listed)


def test_every_public_name_resolves():
    for name in jb.__all__:
        module, attribute = _target(name)
        assert getattr(jb, name) is getattr(importlib.import_module(module), attribute), name


def test_public_functions_and_classes_have_docstrings():
    missing = set()
    for name in jb.__all__:
        obj = getattr(jb, name)
        if inspect.isclass(obj):
            doc = obj.__dict__.get("__doc__")  # its own, not a base class's
            if doc and doc.startswith(f"{obj.__name__}("):
                doc = None  # the signature that dataclasses write in for a missing one
        elif callable(obj):
            doc = getattr(obj, "__doc__", None)
        else:
            continue  # constants (MODELS, SEGMENTS, SEARCH_CODES)
        if not (doc and doc.strip()):
            missing.add(name)
    assert missing <= KNOWN_UNDOCUMENTED, sorted(missing - KNOWN_UNDOCUMENTED)


def test_no_submodule_is_named_like_a_public_name():
    """The import system sets `jaxbrach.<submodule>` when a submodule is imported: one named
    like a public name (a room `solve/`) would replace the function `jb.solve`."""
    submodules = {m.name for m in pkgutil.iter_modules(jb.__path__)}
    assert not submodules & set(jb._EXPORTS), submodules & set(jb._EXPORTS)


def test_public_names_survive_importing_every_submodule():
    out = _run("""
        import importlib, inspect, json, pkgutil
        import jaxbrach.solver.solve, jaxbrach.searcher.run  # before jb.solve / jb.search
        import jaxbrach as jb
        first = {n: inspect.isfunction(getattr(jb, n)) for n in ("solve", "search")}
        for m in pkgutil.walk_packages(jb.__path__, "jaxbrach."):
            if not m.name.endswith(".__main__"):  # these run the command line
                importlib.import_module(m.name)
        wrong = []
        for name, where in jb._EXPORTS.items():
            module, _, attribute = where.partition(":")
            value = getattr(importlib.import_module("jaxbrach." + module), attribute or name)
            if getattr(jb, name) is not value:
                wrong.append(name)
        print(json.dumps({"first": first, "wrong": wrong,
                          "solve": jb.solve is jaxbrach.solver.solve.solve,
                          "search": jb.search is jaxbrach.searcher.run.search}))
    """)
    assert out["first"] == {"solve": True, "search": True}
    assert out["solve"] and out["search"]
    assert out["wrong"] == []


def test_import_loads_neither_matplotlib_nor_scipy():
    out = _run("""
        import json, sys
        import jaxbrach
        print(json.dumps({m: m in sys.modules for m in ("matplotlib", "scipy")}))
    """)
    assert out == {"matplotlib": False, "scipy": False}


# The rooms in data-flow order: a module may import from its own room and rooms of a lower
# rank only (docs/architecture.md); rooms of one rank do not import each other.
ROOM_RANK = {
    "_compat": -1,  # the library workarounds: below everything, importing no room
    "infra": 0,
    "distributed": 0,
    "model": 1,
    "hybrid": 2,
    "gait": 3,
    "solver": 4,
    "stride": 5,
    "files": 5,
    "judge": 6,
    "stability": 6,
    "asymmetric": 8,  # reuses the search's deduplication
    "continuation": 7,
    "searcher": 7,
    "viz": 8,
    "reproduce": 9,
    "cli": 10,
}


def test_imports_point_down_the_rooms():
    package = INIT.parent
    rooms = {p.name for p in package.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms == set(ROOM_RANK), "a new room needs a ROOM_RANK (and docs/architecture.md)"
    upward = []
    for path in package.glob("*/*.py"):
        room = path.parent.name
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level == 2):
                continue  # `from ..room.module import x` and `from .. import room`
            targets = [node.module] if node.module else [a.name for a in node.names]
            for target in targets:
                top = target.split(".")[0]
                if top in ROOM_RANK and top != room and ROOM_RANK[top] >= ROOM_RANK[room]:
                    upward.append(f"{path.relative_to(package)} imports {target}")
    assert not upward, upward


def _package_imports() -> list[tuple[str, str, str, int]]:
    """(importing module, imported module, imported name, line) of every `from ... import`
    inside the package, function-local and TYPE_CHECKING imports included, the imported
    module resolved to its dotted name relative to `jaxbrach` ("" for the package)."""
    package = INIT.parent
    modules = {}
    for path in package.rglob("*.py"):
        parts = path.relative_to(package).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    out = []
    for name, path in modules.items():
        home = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = home.split(".") if home else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "jaxbrach":
                target = node.module.partition(".")[2]
            else:
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}" if target else alias.name
                if sub in modules:  # `from . import module`
                    out.append((name, sub, "", node.lineno))
                else:
                    out.append((name, target, alias.name, node.lineno))
    return out


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    cycles, index, low, stack, on = [], {}, {}, [], set()

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycles_between_modules():
    """No module imports, directly or through others, a module that imports it: not at the
    top, not inside a function, not under TYPE_CHECKING (a cycle hidden in a function is a
    cycle all the same).  The reader sees function-local imports (cli.main's of
    cli.cluster_jobs) and the detector finds a cycle through three modules."""
    imports = _package_imports()
    assert any(a == "cli.main" and b == "cli.cluster_jobs" for a, b, _, _ in imports)
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    graph: dict[str, set[str]] = {}
    for a, b, _, _ in imports:
        if a != b and b != "":
            graph.setdefault(a, set()).add(b)
    assert not _cycles(graph), _cycles(graph)


def test_no_private_names_imported_across_modules():
    """A helper two modules share is a public name of one of them (a private module, named
    with a leading underscore, may export it: `from ._draw import draw`); no module imports
    another's `_private` name.  The package's own `__init__` and the deprecation aliases are
    the only readers of lazily loaded names, and import none."""
    found = [
        f"jaxbrach.{a} imports {name} from jaxbrach.{b} (line {line})"
        for a, b, name, line in _package_imports()
        if name.startswith("_") and not name.startswith("__") and a != b
    ]
    assert not found, found


def test_only_hybrid_integrates():
    """Every diffrax solve of the dynamics is one of hybrid/'s (`run_to_event`, `run_to_time`,
    `run_for_duration`, the stride stages' `run_phase`): no other room imports diffrax's
    `diffeqsolve` or jaxbrach's wrapped one.  The check sees an import it should refuse."""

    def integrating(source: str) -> bool:
        return any(
            isinstance(node, ast.ImportFrom)
            and any(alias.name == "diffeqsolve" for alias in node.names)
            for node in ast.walk(ast.parse(source))
        )

    assert integrating("from .._compat.clip_floor import diffeqsolve")
    assert integrating("def f():\n    from diffrax import diffeqsolve")
    package = INIT.parent
    found = sorted(
        str(path.relative_to(package))
        for path in package.rglob("*.py")
        if integrating(path.read_text())
    )
    assert found == ["hybrid/phases.py", "hybrid/stages.py"], found
    assert "diffrax.diffeqsolve" not in "".join(
        p.read_text() for p in package.rglob("*.py") if p.parent.name not in ("_compat", "hybrid")
    )


def test_every_program_is_compiled_by_infra_jit():
    """No room compiles with `eqx.filter_jit` or `jax.jit` itself: every jaxbrach program goes
    through `infra.jit.jit` (its XLA options, and equinox's checks in jaxbrach's error mode,
    `_compat.error_mode`).  The check sees a decorator and a call it should refuse."""

    def compiles(source: str) -> bool:
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Attribute) and node.attr in ("filter_jit", "jit"):
                if isinstance(node.value, ast.Name) and node.value.id in ("eqx", "jax"):
                    return True
        return False

    assert compiles("@eqx.filter_jit\ndef f(x):\n    return x")
    assert compiles("g = jax.jit(f)")
    assert not compiles("from ..infra.jit import jit\n@jit\ndef f(x):\n    return x")
    package = INIT.parent
    found = sorted(
        str(path.relative_to(package))
        for path in package.rglob("*.py")
        if path.parent.name not in ("infra", "_compat") and compiles(path.read_text())
    )
    assert not found, found


def test_deprecated_names_warn_and_point_to_the_one_plotting_api():
    """The old top-level plotting names still work for one release, each with a
    DeprecationWarning that names its replacement; none is in `__all__`; every replacement
    `jaxbrach.plot.X` exists."""
    import warnings

    assert jb._DEPRECATED and not set(jb._DEPRECATED) & set(jb.__all__)
    for name, (_, instead) in jb._DEPRECATED.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = getattr(jb, name)
        assert callable(value), name
        assert [w.category for w in caught] == [DeprecationWarning], name
        assert instead in str(caught[0].message), name
        target = instead.split("(")[0].removeprefix("jaxbrach.")
        owner = jb.plot if target.startswith("plot.") else jb
        assert callable(getattr(owner, target.removeprefix("plot."))), instead
