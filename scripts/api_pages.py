"""The API reference's pages and nav, generated from the package's folders.

One page per public module (no dotted part starting with ``_``), ``docs/api/<module>.md``,
rendering it with ``::: <module>``; the overview table ``docs/api/index.md`` (one row per
module: the first line of its docstring); and the "API reference" part of
``mkdocs.yml``'s nav, nested as the package is (a subpackage is a section whose first page
is the subpackage itself). So the reference follows the package's layout by construction:
``tests/test_docs_site.py`` runs ``--check``.

Usage::

    python scripts/api_pages.py            # list what would change
    python scripts/api_pages.py --write    # rewrite the pages, the index and the nav
    python scripts/api_pages.py --check    # exit 1 if any of them is out of date
"""

from __future__ import annotations

import ast
import pkgutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "decpomdp"
API = ROOT / "docs" / "api"
MKDOCS = ROOT / "mkdocs.yml"
#: The nav entry under which the reference sits (its lines are replaced up to the file's end).
NAV_START = "  - API reference:\n"

INDEX_HEAD = """# API reference

One page per public module of the package, generated from its docstrings (numpydoc
style) by [mkdocstrings](https://mkdocstrings.github.io/). Names that start with `_` are
private and not listed. The package itself re-exports the verbs (`decpomdp.load`,
`decpomdp.learn`, `decpomdp.plan`, `decpomdp.evaluate`, ...): see [`decpomdp`](decpomdp.md).
"SPEC n" in a docstring refers to section n of [the SPEC](../spec.md); the layout of the
package, one sentence per folder, is on [the architecture page](../architecture.md).

These pages, this table and the nav are written by `python scripts/api_pages.py --write`;
`tests/test_docs_site.py` fails when they fall behind the package.

| module | what it holds |
|---|---|
"""


def public_modules() -> list[tuple[str, Path, bool]]:
    """``(dotted name, source file, is a package)`` of every public module, sorted by name."""
    found = [("decpomdp", PACKAGE / "__init__.py", True)]
    stack = [(PACKAGE, "decpomdp")]
    while stack:
        folder, prefix = stack.pop()
        for info in pkgutil.iter_modules([str(folder)]):
            if info.name.startswith("_"):
                continue
            name = f"{prefix}.{info.name}"
            if info.ispkg:
                found.append((name, folder / info.name / "__init__.py", True))
                stack.append((folder / info.name, name))
            else:
                found.append((name, folder / f"{info.name}.py", False))
    return sorted(found)


def summary(path: Path) -> str:
    """The first line of a module's docstring, for the overview table."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    first = doc.strip().split("\n\n")[0].replace("\n", " ").strip()
    return first.replace("|", "\\|")


def page(name: str) -> str:
    return f"# `{name}`\n\n::: {name}\n"


def index(modules: list[tuple[str, Path, bool]]) -> str:
    rows = [f"| [`{name}`]({name}.md) | {summary(path)} |" for name, path, _ in modules]
    return INDEX_HEAD + "\n".join(rows) + "\n"


def nav(modules: list[tuple[str, Path, bool]]) -> str:
    """The nav's API part: top-level modules and packages in order, packages as sections."""
    packages = {name for name, _, is_pkg in modules if is_pkg}
    lines = [NAV_START, "      - Overview: api/index.md\n", "      - decpomdp: api/decpomdp.md\n"]

    def children(parent: str) -> list[str]:
        depth = parent.count(".") + 1
        return [n for n, _, _ in modules if n.startswith(parent + ".") and n.count(".") == depth]

    def emit(name: str, indent: int) -> None:
        pad = " " * indent
        if name in packages:
            lines.append(f"{pad}- {name}:\n")
            lines.append(f"{pad}    - {name}: api/{name}.md\n")
            for child in children(name):
                emit(child, indent + 4)
        else:
            lines.append(f"{pad}- {name}: api/{name}.md\n")

    for child in children("decpomdp"):
        emit(child, 6)
    return "".join(lines)


def wanted() -> dict[Path, str]:
    """Every generated file and its content."""
    modules = public_modules()
    files = {API / f"{name}.md": page(name) for name, _, _ in modules}
    files[API / "index.md"] = index(modules)
    text = MKDOCS.read_text(encoding="utf-8")
    head = text[: text.index(NAV_START)]
    files[MKDOCS] = head + nav(modules)
    return files


def stale() -> tuple[list[Path], list[Path]]:
    """(files to write, pages to delete)."""
    files = wanted()
    changed = [p for p, t in files.items() if not p.is_file() or p.read_text(encoding="utf-8") != t]
    extra = [p for p in API.glob("*.md") if p not in files]
    return changed, extra


def main(argv: list[str]) -> int:
    changed, extra = stale()
    if "--write" in argv:
        for path, text in wanted().items():
            if path in changed:
                path.write_text(text, encoding="utf-8")
        for path in extra:
            path.unlink()
        return 0
    for path in changed:
        print(f"out of date: {path.relative_to(ROOT)}")
    for path in extra:
        print(f"documents no public module: {path.relative_to(ROOT)}")
    if "--check" in argv:
        return 1 if changed or extra else 0
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
