"""The documentation site covers the package: every public module has an API page in the nav.

``make docs`` (``mkdocs build --strict``) fails on broken links and malformed docstrings,
but a module that nobody gave a page would pass unnoticed; this test lists the package's
public modules (no name part starting with ``_``) and asks for ``docs/api/<module>.md``
rendering it with ``::: <module>``, listed in ``mkdocs.yml``'s nav.
"""

from __future__ import annotations

import pkgutil
from pathlib import Path

import yaml

import decpomdp

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"


def public_modules() -> list[str]:
    """Every module and subpackage of ``decpomdp`` whose dotted name has no ``_`` part."""
    # iter_modules on the folders, not walk_packages: nothing is imported, so an optional
    # extra that is missing (PettingZoo, Ray) cannot hide a module.
    names = ["decpomdp"]
    stack = [(Path(decpomdp.__file__).parent, "decpomdp")]
    while stack:
        folder, prefix = stack.pop()
        for info in pkgutil.iter_modules([str(folder)]):
            if info.name.startswith("_"):
                continue
            name = f"{prefix}.{info.name}"
            names.append(name)
            if info.ispkg:
                stack.append((folder / info.name, name))
    return sorted(names)


def nav_pages(node) -> list[str]:
    """The page paths of a mkdocs nav (nested lists of one-key dicts)."""
    if isinstance(node, str):
        return [node]
    if isinstance(node, list):
        return [page for item in node for page in nav_pages(item)]
    if isinstance(node, dict):
        return [page for value in node.values() for page in nav_pages(value)]
    return []


def test_the_package_has_public_modules():
    modules = public_modules()
    expected = {"decpomdp.learning.learner", "decpomdp.planning.mbdp.planner", "decpomdp.sweeps"}
    assert expected <= set(modules)


def test_every_public_module_has_an_api_page():
    missing = [m for m in public_modules() if not (API / f"{m}.md").is_file()]
    assert not missing, f"no API page for {missing}: add docs/api/<module>.md and its nav entry"
    for module in public_modules():
        text = (API / f"{module}.md").read_text(encoding="utf-8")
        assert f"\n::: {module}\n" in f"\n{text}", f"docs/api/{module}.md does not render {module}"


def test_every_api_page_is_a_module_and_in_the_nav():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    pages = set(nav_pages(config["nav"]))
    modules = set(public_modules())
    for path in sorted(API.glob("*.md")):
        if path.name == "index.md":
            continue
        assert path.stem in modules, f"docs/api/{path.name} documents no public module"
        assert f"api/{path.name}" in pages, f"docs/api/{path.name} is not in mkdocs.yml's nav"
    assert "api/index.md" in pages


def _roles():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "griffe_roles.py"
    spec = importlib.util.spec_from_file_location("griffe_roles", path)
    roles = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(roles)
    return roles


def test_sphinx_roles_become_code_spans():
    """The site's Griffe extension shows a role as Sphinx would, as a code span."""
    text = (":func:`~decpomdp.simulate.step` and :class:`decpomdp.budget.Budget`, "
            ":meth:`Policy.act`, :py:mod:`the simulator <decpomdp.simulate>`; `plain`")
    assert _roles().convert(text) == ("``step`` and ``decpomdp.budget.Budget``, "
                                      "``Policy.act``, ``the simulator``; `plain`")


def test_spec_citations_in_docstrings_link_to_the_spec_page():
    """Every numbered section of the SPEC page has an anchor, equal to the id the page's
    Markdown gives its heading; docstring citations link there, unknown sections stay text."""
    import markdown

    roles = _roles()
    anchors = roles.spec_anchors()
    spec_text = (Path(__file__).resolve().parents[1] / "docs" / "spec.md").read_text()
    html = markdown.markdown(spec_text, extensions=["toc"])
    assert len(anchors) >= 11
    for anchor in anchors.values():
        assert f'id="{anchor}"' in html
    assert roles.convert("(SPEC 10; SPEC 4.2)") == (
        f"([SPEC 10](../spec.md#{anchors['10']}); [SPEC 4.2](../spec.md#{anchors['4']}))")
    assert roles.convert("SPEC 99") == "SPEC 99"


def test_description_after_the_colon_is_shown_as_a_description():
    """``name : a sentence.`` entries become ``name`` + description; typed entries and
    other sections are left alone."""
    text = ("Summary.\n\nParameters\n----------\nmodel : the model.\ngamma : float\n"
            "    The discount.\n\nNotes\n-----\nx : y.\n")
    assert _roles().untyped_entries(text) == (
        "Summary.\n\nParameters\n----------\nmodel\n    the model.\ngamma : float\n"
        "    The discount.\n\nNotes\n-----\nx : y.")


def test_the_api_pages_index_and_nav_follow_the_package():
    """``scripts/api_pages.py --write`` made the reference from the folders; nothing drifted."""
    import importlib.util

    path = ROOT / "scripts" / "api_pages.py"
    spec = importlib.util.spec_from_file_location("api_pages", path)
    pages = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pages)
    changed, extra = pages.stale()
    assert not changed and not extra, (
        f"out of date: {[str(p) for p in changed + extra]}: run python scripts/api_pages.py --write"
    )
