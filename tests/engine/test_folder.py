"""decpomdp.engine.folder: a results folder's run names the commit it started at."""

from __future__ import annotations

from decpomdp._provenance import git_commit
from decpomdp.engine.folder import results_folder


def test_the_commit_is_read_as_the_run_starts(tmp_path, monkeypatch):
    """The commit is read on entering the folder and kept: a commit made while the cells run
    (simulated: the reader would now answer something else) does not reach their records."""
    import decpomdp._provenance as provenance

    git_commit.cache_clear()
    with results_folder(tmp_path / "out", "local", 1, None) as (cells_dir, _):
        assert cells_dir.is_dir() and git_commit.cache_info().currsize == 1
        at_start = git_commit()
        monkeypatch.setattr(provenance, "_repo_root", lambda: None)  # a later read: None
        assert provenance.provenance("x")["commit"] == at_start
    git_commit.cache_clear()


def test_a_measured_run_records_its_start_and_writes_atomically(tmp_path, monkeypatch):
    """MeasuredRun (the benchmarks' records): provenance and load taken at the start, the
    fields between them and the run's load after and seconds, written as indented JSON."""
    import json
    import os

    from decpomdp._provenance import MeasuredRun

    loads = iter([(1.0, 2.0, 3.0), (4.0, 5.0, 6.0)])
    monkeypatch.setattr(os, "getloadavg", lambda: next(loads))
    run = MeasuredRun("bench x --json out.json")
    record = run.record(rows=[1, 2], what="µs")
    assert list(record) == ["command", "provenance", "rows", "what", "load_average_before",
                            "load_average_after", "seconds"]
    assert record["provenance"]["command"] == "bench x --json out.json"
    assert record["load_average_before"] == [1.0, 2.0, 3.0]
    assert record["load_average_after"] == [4.0, 5.0, 6.0] and record["seconds"] >= 0
    run.write(tmp_path / "out.json", record)
    assert json.loads((tmp_path / "out.json").read_text(encoding="utf-8")) == record
    assert "µs" in (tmp_path / "out.json").read_text(encoding="utf-8")
    assert not list(tmp_path.glob(".*tmp*"))
