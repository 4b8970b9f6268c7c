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
