"""The docs build renders the test run's executed notebooks only where their cells are the
repository's (docs/hooks/notebooks.py; needs the docs tools: skipped without mkdocs)."""

import importlib.util
import json
import os
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
ROOT = Path(__file__).resolve().parent.parent


def _hook():
    spec = importlib.util.spec_from_file_location("nbhook", ROOT / "docs/hooks/notebooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _notebook(path: Path, sources, outputs=()):
    cells = [
        {"cell_type": "code", "source": src, "metadata": {}, "outputs": list(outputs),
         "execution_count": None, "id": f"c{i}"}
        for i, src in enumerate(sources)
    ]  # fmt: skip
    doc = {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))


def test_executed_copy_is_used_only_with_the_same_cells(tmp_path, monkeypatch):
    hook = _hook()
    repo = tmp_path / "repo" / "nb.ipynb"
    copy = tmp_path / "kept" / "notebooks" / "nb.ipynb"
    _notebook(repo, ["x = 1", "print(x)"])
    monkeypatch.delenv("JAXBRACH_EXECUTED_NOTEBOOKS", raising=False)
    assert hook.executed_copy(repo) is None  # not asked for
    monkeypatch.setenv("JAXBRACH_EXECUTED_NOTEBOOKS", str(tmp_path / "kept"))
    assert hook.executed_copy(repo) is None  # no copy kept
    out = [{"output_type": "stream", "name": "stdout", "text": "1\n"}]
    _notebook(copy, ["x = 1", ["print", "(x)"]], out)  # same source, split in lines
    assert hook.executed_copy(repo) == copy
    os.utime(copy, (1e9, 1e9))  # run before the notebook (or the package) last changed
    assert hook.executed_copy(repo) is None
    _notebook(copy, ["x = 2", "print(x)"], out)  # a stale copy
    assert hook.executed_copy(repo) is None
    copy.write_text("{not json")
    assert hook.executed_copy(repo) is None
