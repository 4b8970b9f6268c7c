"""Reference rows are computed once per model and settings (decpomdp._cache): one cache
entry per cell (a suite method on the model), so SMALL's rows are seven cells: init,
random, the MMDP, the two bounds, MBDP and the 2-node controllers."""

import json

import numpy as np
import pytest

from decpomdp._cache import ResultCache, cache_dir
from decpomdp.evaluation.report import ProtocolConfig
from decpomdp.learning import LearnerConfig
from decpomdp.problems import load
from decpomdp.suite.table1 import reference_rows

SMALL = ProtocolConfig(trials=8, steps=0, planner_sizes="2", planner_work_limit=60,
                       bound_work_limit=3000, mbdp_max_trees=1)


@pytest.fixture()
def tiger():
    return load("dectiger", discount=SMALL.discount)


def _plain(rows: dict) -> dict:
    return {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in rows.items()}


def test_second_call_reads_every_row_from_the_cache(tiger, tmp_path):
    learner = LearnerConfig(discount=SMALL.discount)
    cache = ResultCache(folder=tmp_path)
    first = reference_rows(tiger, SMALL, learner, cache)
    assert (cache.hits, cache.misses) == (0, 7)
    seen = []
    again = ResultCache(folder=tmp_path)
    second = reference_rows(tiger, SMALL, learner, again, say=seen.append)
    assert (again.hits, again.misses) == (7, 0)
    assert seen == []  # nothing recomputed, so nothing announced
    assert _plain(second) == _plain(first)


def test_rows_are_the_same_on_a_slow_machine(tiger, tmp_path, slow_machine):
    """Work budgets make the bound and planner rows a function of the model and settings:
    recomputed with a clock that runs 100x fast (a slow, loaded machine), every digit is
    the same; the work limits bind (the rows say "work")."""
    learner = LearnerConfig(discount=SMALL.discount)
    first = _plain(reference_rows(tiger, SMALL, learner, ResultCache(enabled=False)))
    slow_machine(100.0)
    slow = _plain(reference_rows(tiger, SMALL, learner, ResultCache(enabled=False)))
    for rows in (first, slow):
        for detail in [rows["pomdp_detail"], rows["decentralized_detail"],
                       rows["planner_detail"]["best"],
                       *rows["planner_detail"]["tried"]]:
            detail.pop("seconds")
    assert first["pomdp_detail"]["budget"] == "work"
    assert first["decentralized_detail"]["budget"] == "work"
    assert {t["method"]: t["budget"] for t in first["planner_detail"]["tried"]}[
        "controllers"] == "work"
    np.testing.assert_equal(slow, first)


def test_a_row_a_safety_stop_ended_is_not_cached(tiger, tmp_path, slow_machine):
    """A time limit that binds makes the row machine-dependent: it is reported, marked
    incomplete, and recomputed next time instead of read from the cache."""
    learner = LearnerConfig(discount=SMALL.discount)
    config = ProtocolConfig(trials=8, steps=0, planner_sizes="2", planner_work_limit=60,
                            planner_time_limit=1e6,
                            bound_work_limit=10**7, bound_time_limit=0.5, mbdp_max_trees=0)
    slow_machine(1000.0)
    cache = ResultCache(folder=tmp_path)
    rows = reference_rows(tiger, config, learner, cache)
    assert rows["pomdp_detail"]["budget"] == "time" and rows["pomdp_detail"]["complete"] is False
    assert rows["decentralized_detail"]["budget"] == "time"
    assert cache.incomplete == 2
    again = ResultCache(folder=tmp_path)
    reference_rows(tiger, config, learner, again)
    assert again.misses == 2 and again.hits == 4  # only the two bounds' rows are computed again


def test_disabled_cache_recomputes_and_stores_nothing(tiger, tmp_path):
    learner = LearnerConfig(discount=SMALL.discount)
    config = ProtocolConfig(
        trials=8, steps=0, planner_sizes="", bound_time_limit=0, mbdp_max_trees=0
    )
    off = ResultCache(enabled=False, folder=tmp_path)
    said = []
    rows = reference_rows(tiger, config, learner, off, say=said.append)
    assert (off.hits, off.misses) == (0, 3)  # init, random, the MMDP: the rest are skipped
    assert not any(tmp_path.iterdir())
    assert len(said) == 2  # untrained/random and MMDP named as they are computed
    on = ResultCache(folder=tmp_path)
    assert _plain(reference_rows(tiger, config, learner, on)) == _plain(rows)


def test_key_covers_model_and_settings(tiger, tmp_path):
    config = ProtocolConfig(
        trials=8, steps=0, planner_sizes="", bound_time_limit=0, mbdp_max_trees=0
    )
    learner = LearnerConfig(discount=config.discount)
    cache = ResultCache(folder=tmp_path)
    reference_rows(tiger, config, learner, cache)
    # another learner setting changes only the untrained rows (init and random)
    cache2 = ResultCache(folder=tmp_path)
    reference_rows(tiger, config, LearnerConfig(discount=config.discount, tau=3.0), cache2)
    assert (cache2.hits, cache2.misses) == (1, 2)
    # another model (same name, other content) misses everything
    other = load("dectiger", discount=0.9)
    config9 = ProtocolConfig(trials=8, steps=0, planner_sizes="", discount=0.9, bound_time_limit=0,
                             mbdp_max_trees=0)
    cache3 = ResultCache(folder=tmp_path)
    reference_rows(other, config9, LearnerConfig(discount=0.9), cache3)
    assert cache3.hits == 0


def test_damaged_or_foreign_entries_are_recomputed(tmp_path):
    cache = ResultCache(folder=tmp_path)
    calls = []
    key = {"model": "m", "content_hash": "abc"}
    assert cache.get_or_compute("kind", key, lambda: calls.append(1) or {"x": 1.5}) == {"x": 1.5}
    (entry,) = (tmp_path / "kind").iterdir()
    entry.write_text("{not json")
    assert cache.get_or_compute("kind", key, lambda: calls.append(2) or {"x": 2.5}) == {"x": 2.5}
    record = json.loads(entry.read_text())
    record["key"]["content_hash"] = "other"  # a file whose stored key differs is not trusted
    entry.write_text(json.dumps(record))
    assert cache.get_or_compute("kind", key, lambda: calls.append(3) or {"x": 3.5}) == {"x": 3.5}
    assert calls == [1, 2, 3]


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("DECPOMDP_CACHE_DIR", str(tmp_path / "here"))
    assert cache_dir() == tmp_path / "here"
    monkeypatch.delenv("DECPOMDP_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "decpomdp"
