"""mkdocs hook: the notebooks in `notebooks/` become pages under `notebooks/`.

They stay where the tests (nbmake) run them; this hook adds each `notebooks/*.ipynb` to the
site's files before mkdocs-jupyter looks at them (a higher event priority), so that
mkdocs-jupyter executes and renders them (`execute: true` in mkdocs.yml: the outputs are
never committed).  The notebooks read `CI=1` for their small sizes; the docs build sets it
unless it is set already.

Where the test run has just executed a notebook (JAXBRACH_EXECUTED_NOTEBOOKS=DIR, set by
`.ci/run`: tests/conftest.py keeps each notebook nbmake ran without error), the page is
rendered from that executed copy instead of executing it again, provided its cells are the
repository notebook's, source for source, and it is newer than the notebook and every
module of the package (a stale or foreign copy: the notebook is executed anew).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

log = logging.getLogger("mkdocs.hooks.notebooks")


def repository(config) -> Path:
    """The repository's root (docs/ and notebooks/ are in it)."""
    return Path(config["docs_dir"]).resolve().parent


def _sources(path: Path) -> list[tuple[str, str]]:
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    text = [c["source"] if isinstance(c["source"], str) else "".join(c["source"]) for c in cells]
    return [(c["cell_type"], t) for c, t in zip(cells, text, strict=True)]


def _newest_source(path: Path) -> float:
    """The latest modification time of the notebook at `path` and of the package's modules."""
    package = path.resolve().parent.parent / "jaxbrach"
    return max([path.stat().st_mtime] + [f.stat().st_mtime for f in package.rglob("*.py")])


def executed_copy(path: Path) -> Path | None:
    """The test run's executed copy of the notebook at `path`, if there is one with the
    same cells, run after the notebook and the package last changed."""
    folder = os.environ.get("JAXBRACH_EXECUTED_NOTEBOOKS")
    if not folder:
        return None
    copy = Path(folder) / "notebooks" / path.name
    try:
        same = copy.is_file() and _sources(copy) == _sources(path)
    except (OSError, ValueError, KeyError) as err:  # unreadable copy: execute the notebook
        log.info("%s: its executed copy cannot be read (%s); executing it", path.name, err)
        return None
    if copy.is_file() and not same:
        log.info("%s: its executed copy %s has other cells; executing it", path.name, copy)
    if same and copy.stat().st_mtime < _newest_source(path):
        log.info("%s: its executed copy %s is older than the code; executing it", path.name, copy)
        return None
    return copy if same else None


@event_priority(100)  # before mkdocs-jupyter's on_files (priority 0) wraps notebooks
def on_files(files, config):
    """Add every notebook as `notebooks/NAME.ipynb`."""
    os.environ.setdefault("CI", "1")
    root = repository(config)
    ignore = config["plugins"]["mkdocs-jupyter"].config["execute_ignore"]
    for path in sorted((root / "notebooks").glob("*.ipynb")):
        uri = f"notebooks/{path.name}"
        if files.get_file_from_path(uri) is not None:
            continue
        copy = executed_copy(path)
        if copy is None:  # a File read from the repository's root, executed by mkdocs-jupyter
            files.append(File(uri, str(root), config["site_dir"], config["use_directory_urls"]))
            continue
        log.info("%s: rendered from the test run's executed copy (%s)", uri, copy)
        src = str(copy.resolve().parent.parent)  # DIR, holding notebooks/NAME.ipynb
        files.append(File(uri, src, config["site_dir"], config["use_directory_urls"]))
        ignore.append(str(copy.resolve()))  # PurePath.match of the whole path: not executed
    return files
