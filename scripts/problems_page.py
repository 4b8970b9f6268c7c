"""The table of docs/problems.md, made from the bundled problems themselves.

    .venv/bin/python scripts/problems_page.py            # print the table
    .venv/bin/python scripts/problems_page.py --write    # rewrite it between the page's markers

One row per name of ``decpomdp.available()``: the sizes ``decpomdp info`` prints (read
from the model's own properties, so a factored model is never flattened), the model's own
discount, the literature criterion of the default suite (``suite.toml``), the horizons of
the known optima in ``optima.csv``, where the model comes from and the first 12 hex digits
of its ``content_hash()``. tests/test_problems_page.py checks the page against
:func:`render`.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from decpomdp import _blocks

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "problems.md"
NAME = "problems-table"
START, END = _blocks.markers(NAME)
HEADER = ("| Problem | Agents | States | Actions per agent | Observations per agent "
          "| Discount | Literature criterion | Known optima (horizons) | Source | Content hash |\n"
          "|---|---:|---:|---|---|---|---|---|---|---|")


def discount_text(gamma: float) -> str:
    """``gamma`` in its shortest decimal form; MADP's single-precision ``0.9``
    (0.8999999761581421) says so, since it is a criterion of its own."""
    for digits in range(1, 16):
        short = f"{gamma:.{digits}g}"
        if abs(float(short) - gamma) <= 1e-12:
            return short
        if float(np.float32(float(short))) == gamma:
            return f"{short} (single precision)"
    return repr(gamma)


def horizons_text(horizons: list[int]) -> str:
    """``[1, 2, 3, 4, 5, 6, 10]`` -> ``"1-6, 10"`` (runs of three or more joined by a dash)."""
    values = sorted(set(horizons))
    runs: list[list[int]] = []
    for h in values:
        if runs and h == runs[-1][-1] + 1:
            runs[-1].append(h)
        else:
            runs.append([h])
    parts: list[str] = []
    for run in runs:
        if len(run) >= 3:
            parts.append(f"{run[0]}-{run[-1]}")
        else:
            parts.extend(str(h) for h in run)
    return ", ".join(parts)


def optima_text(problem: str) -> str:
    """The horizons of ``problem``'s known optima, per discount, in the file's order."""
    from decpomdp.problems.optima import optima

    by_discount: dict[str, list[int]] = {}
    for row in optima():
        if row.problem == problem:
            by_discount.setdefault(discount_text(row.discount), []).append(row.horizon)
    return "; ".join(f"γ {gamma}: {horizons_text(hs)}" for gamma, hs in by_discount.items())


def literature_text(problem: str, criteria: dict[str, tuple[int, float] | str]) -> str:
    """The default suite's literature criterion of ``problem``, or why it has none."""
    if problem not in criteria:
        return "not in the suite (its numbers are a syntax example)"
    given = criteria[problem]
    if isinstance(given, str):
        return given
    horizon, gamma = given
    return f"H {horizon}, γ {discount_text(gamma)}"


def source_text(problem: str) -> str:
    """The bundled file's name, or the function a built-in problem is made by."""
    from decpomdp.errors import ProblemNotFound
    from decpomdp.problems import bundled_path, parameters

    try:
        parameters(problem)
        built_in = True
    except ProblemNotFound:
        built_in = False
    try:
        path = bundled_path(problem)
    except ProblemNotFound:
        path = None
    if path is not None:
        name = f"`{path.name}.*`" if path.name.endswith(".toi-dpomdp") else f"`{path.name}`"
        return f"{name} (also built in)" if built_in else name
    return "built in"


def rows() -> list[dict]:
    """One dict per bundled problem, in ``available()`` order."""
    from decpomdp.commands.info import describe
    from decpomdp.problems import available, load
    from decpomdp.suite import default_suite_path, load_suite

    spec = load_suite(default_suite_path())
    literature = next(c for c in spec.criteria if c.name == "literature")
    criteria = {p.name: spec.criterion_for(p, literature) for p in spec.problems}
    out = []
    for problem in available():
        with warnings.catch_warnings():  # the syntax example's out-of-range entries
            warnings.simplefilter("ignore")
            model = load(problem)
        info = describe(model)
        out.append({
            "problem": problem,
            "agents": info["agents"],
            "states": info["states"],
            "actions": info["actions"],
            "observations": info["observations"],
            "discount": discount_text(info["discount"]),
            "literature": literature_text(problem, criteria),
            "optima": optima_text(problem) or "none",
            "source": source_text(problem),
            "hash": model.content_hash()[:12],
        })
    return out


def render(table: list[dict] | None = None) -> str:
    """The Markdown table of :func:`rows`."""
    table = rows() if table is None else table
    lines = [HEADER]
    for r in table:
        lines.append(
            f"| `{r['problem']}` | {r['agents']} | {r['states']:,} "
            f"| {', '.join(map(str, r['actions']))} | {', '.join(map(str, r['observations']))} "
            f"| {r['discount']} | {r['literature']} | {r['optima']} | {r['source']} "
            f"| `{r['hash']}` |")
    return "\n".join(lines)


def quoted(text: str) -> str:
    """The table between the page's markers."""
    try:
        return _blocks.block(text, NAME, where=str(PAGE))
    except ValueError as error:
        raise SystemExit(str(error)) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true",
                        help=f"rewrite the table in {PAGE.relative_to(ROOT)}")
    args = parser.parse_args(argv)
    table = render()
    if not args.write:
        print(table)
        return 0
    text = PAGE.read_text(encoding="utf-8")
    quoted(text)  # the page has the block
    PAGE.write_text(_blocks.replace_block(text, NAME, table), encoding="utf-8")
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
