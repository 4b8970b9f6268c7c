"""docs/problems.md's table is scripts/problems_page.py's rendering of the bundled problems."""

from __future__ import annotations

from pathlib import Path

import pytest

import decpomdp

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("scripts/problems_page.py")


@pytest.fixture(scope="module")
def rows(script):
    return script.rows()


def test_the_table_is_the_rendering_of_the_bundled_problems(script, rows):
    page = (ROOT / "docs" / "problems.md").read_text(encoding="utf-8")
    assert script.quoted(page) == script.render(rows), (
        "docs/problems.md's table is out of date: run python scripts/problems_page.py --write")


def test_every_bundled_problem_is_listed_once(rows):
    assert [r["problem"] for r in rows] == decpomdp.available()


def test_a_row_says_what_the_model_and_the_data_files_say(rows):
    tiger = next(r for r in rows if r["problem"] == "dectiger")
    assert (tiger["agents"], tiger["states"], tiger["actions"], tiger["observations"]) == (
        2, 2, [3, 3], [2, 2])
    assert tiger["hash"] == decpomdp.load("dectiger").content_hash()[:12]
    assert tiger["literature"] == "H 6, γ 1"
    assert tiger["optima"].startswith("γ 1: 1-8")
    assert tiger["source"] == "`dectiger.dpomdp` (also built in)"
    corridors = next(r for r in rows if r["problem"] == "twoCorridors_2")
    assert corridors["states"] == 6561 and corridors["source"] == "`twoCorridors_2.toi-dpomdp.*`"


def test_the_formatting_helpers(script):
    assert script.horizons_text([10, 1, 2, 3, 4, 5, 6]) == "1-6, 10"
    assert script.horizons_text([2, 3, 5]) == "2, 3, 5"
    assert script.discount_text(0.8999999761581421) == "0.9 (single precision)"
    assert script.discount_text(0.9500000000000001) == "0.95"
    assert script.discount_text(1.0) == "1"
