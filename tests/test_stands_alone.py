"""The repository stands alone: what a clone holds never points outside it.

The project's physics, conventions and JSON keys are documented in its own pages
(docs/physics.md, docs/published-gaits.md, docs/json.md, docs/cli.md).  So:

- no file of the repository, this one included, names the team's working notes kept beside
  the repository (the strings of `OUTSIDE`: their folder, its spec folder and their three
  pages, put together from their parts here so that this file names none of them); and
- every relative link of README.md and of the documentation pages (docs/**/*.md) to a local
  file points to a file of the repository, or to one the documentation build generates
  (docs/hooks/figures.py: the figures; docs/hooks/notebooks.py: notebooks/*.ipynb as the
  pages notebooks/NAME.ipynb); a documentation page's link stays inside docs/ (where mkdocs
  resolves it), and its anchor (into another page or its own) is one of that page's
  headings, as mkdocs makes them (`mkdocs build --strict` validates anchors too).

"The repository" is what `git ls-files` lists, plus new files not yet added that git does
not ignore (they are committed with the change that made them).  No jax: a few file reads.
"""

from __future__ import annotations

import ast
import re
import subprocess
import unicodedata
from pathlib import Path, PurePosixPath

import pytest

ROOT = Path(__file__).resolve().parent.parent
_NOTES = "sha" + "red"  # the notes' folder beside the repository, in parts
OUTSIDE = ("../" + _NOTES, _NOTES + "/spec", *(f"{page}.md" for page in ("MODELS", "CLI", "STYLE")))


def repository_files() -> list[str]:
    """The repository's files (POSIX paths from the root) that exist in the work tree."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.skip(f"not a git checkout ({e})")
    names = sorted({n for n in out.decode("utf-8").split("\0") if n})
    return [n for n in names if (ROOT / n).is_file()]


def text_of(name: str) -> str | None:
    """The file's text, or None for a binary file (a NUL byte, or not UTF-8)."""
    data = (ROOT / name).read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def test_no_file_points_outside_the_repository():
    offending = []
    for name in repository_files():
        text = text_of(name)
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            found = [s for s in OUTSIDE if s in line]
            if found:
                offending.append(f"{name}:{number}: {', '.join(found)}: {line.strip()[:100]}")
    assert not offending, (
        "these lines cite files outside the repository; cite the project's own pages "
        "instead (docs/physics.md, docs/published-gaits.md, docs/json.md, docs/cli.md):\n"
        + "\n".join(offending)
    )


# --------------------------------------------------------------------------- links
FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")
LINK = re.compile(r"\]\(\s*<?([^)\s>]+)>?")  # [text](target ...) and ![alt](target)
REFERENCE = re.compile(r"^\s{0,3}\[(?!\^)[^\]]+\]:\s*<?([^\s>]+)>?")  # [name]: target
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
HEADING_ID = re.compile(r"\{[^}]*#([\w.:-]+)[^}]*\}\s*$")
HTML_ID = re.compile(r"""\bid\s*=\s*["']([^"']+)["']""")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, ...
GENERATED_ANCHORS = {  # anchors that the hooks write into a page with this marker
    "<!-- cli:commands -->": re.compile(r"jaxbrach(-[a-z0-9-]+)?$"),  # docs/hooks/cli.py
    "<!-- api:": re.compile(r"jaxbrach\..+$"),  # docs/hooks/reference.py (mkdocstrings)
}


def prose_lines(text: str, blank_code: bool = True):
    """(line number, line) outside fenced code blocks, inline code spans blanked unless
    `blank_code` is false."""
    fenced = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield (
                number,
                CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line) if blank_code else line,
            )


def links(text: str):
    """(line number, target) of every Markdown link, image and reference definition."""
    for number, line in prose_lines(text):
        for m in LINK.finditer(line):
            yield number, m.group(1)
        m = REFERENCE.match(line)
        if m:
            yield number, m.group(1)


def slugify(text: str) -> str:
    """A heading's anchor as Python-Markdown's toc extension makes it (mkdocs' default):
    markup dropped, ASCII only, punctuation dropped, lowercased, spaces and hyphens -> '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text).replace("`", "").replace("*", "")
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def anchors(text: str) -> tuple[set[str], list[re.Pattern]]:
    """The anchors of a page (headings, explicit ids), and the patterns of the anchors its
    hooks generate."""
    found: set[str] = set()
    counts: dict[str, int] = {}
    for _, line in prose_lines(text, blank_code=False):
        found.update(HTML_ID.findall(line))
        m = HEADING.match(line)
        if not m:
            continue
        title = m.group(2)
        explicit = HEADING_ID.search(title)
        if explicit:
            found.add(explicit.group(1))
            continue
        slug = slugify(title)
        n = counts.get(slug, 0)
        counts[slug] = n + 1
        found.add(slug if n == 0 else f"{slug}_{n}")
    generated = [pattern for marker, pattern in GENERATED_ANCHORS.items() if marker in text]
    return found, generated


def generated_docs_files(files: set[str]) -> set[str]:
    """Docs-relative paths the documentation build adds to the site."""
    out = set()
    tree = ast.parse((ROOT / "docs/hooks/figures.py").read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "FIGURES" for t in node.targets
        ):
            out.update(ast.literal_eval(node.value))  # site path -> file the commands write
    assert out, "docs/hooks/figures.py has no FIGURES"
    # docs/hooks/notebooks.py: each notebooks/NAME.ipynb becomes the page notebooks/NAME.ipynb
    out.update(f for f in files if re.fullmatch(r"notebooks/[^/]+\.ipynb", f))
    return out


def normalise(path: PurePosixPath) -> PurePosixPath | None:
    """`path` with '.' and '..' resolved; None where it climbs above the root."""
    parts: list[str] = []
    for part in path.parts:
        if part == "..":
            if not parts:
                return None
            parts.pop()
        elif part != ".":
            parts.append(part)
    return PurePosixPath(*parts)


def test_relative_links_point_to_files_of_the_repository():
    files = repository_files()
    present = set(files)
    pages = [f for f in files if f == "README.md" or re.fullmatch(r"docs/.+\.md", f)]
    assert "README.md" in pages and "docs/physics.md" in pages
    generated = generated_docs_files(present)
    page_anchors = {}
    broken = []
    for page in pages:
        text = text_of(page)
        here = PurePosixPath(page).parent
        in_docs = page.startswith("docs/")
        for number, target in links(text):
            if SCHEME.match(target) or target.startswith("/"):
                continue  # a web address, a site-absolute path
            path, _, anchor = target.partition("#")
            resolved = normalise(here / path) if path else PurePosixPath(page)
            where = f"{page}:{number}: {target}"
            if resolved is None:
                broken.append(f"{where}: leaves the repository")
                continue
            name = str(resolved)
            if in_docs:
                if not name.startswith("docs/"):
                    broken.append(f"{where}: outside docs/, which mkdocs cannot resolve")
                    continue
                if name not in present and name[len("docs/") :] not in generated:
                    broken.append(f"{where}: no such file (nor one the docs build generates)")
                    continue
                if anchor and name.endswith(".md"):
                    if name not in page_anchors:
                        page_anchors[name] = anchors(text_of(name))
                    ids, patterns = page_anchors[name]
                    if anchor not in ids and not any(p.match(anchor) for p in patterns):
                        broken.append(f"{where}: {name} has no heading with anchor #{anchor}")
            elif name not in present and not (ROOT / name).is_dir():
                broken.append(f"{where}: no such file in the repository")
    assert not broken, "broken relative links:\n" + "\n".join(broken)


@pytest.mark.parametrize(
    "heading, anchor",
    [
        ("## Interrupt and resume: `--resume`", "interrupt-and-resume-resume"),
        ("## Finding gaits: the search map", "finding-gaits-the-search-map"),
        ("## What `jaxbrach reproduce` checks", "what-jaxbrach-reproduce-checks"),
        ("### `solve` (and every \"solve-style\" object below)",
         "solve-and-every-solve-style-object-below"),
        ("## Two-link → three-link", "two-link-three-link"),
    ],
)  # fmt: skip
def test_anchors_are_made_as_mkdocs_makes_them(heading, anchor):
    assert anchor in anchors(heading + "\n")[0]
