"""The cell engine that the sweeps and the suite both run on.

An experiment is a list of independent *cells*; each has an identity (everything its
result depends on) and a key hashed from it (:mod:`~decpomdp.engine.cells`). A backend
runs the cells' tasks in parallel, on a local process pool or on Ray
(:mod:`~decpomdp.engine.backends`), and a results folder keeps one JSON file per
finished cell, so an interrupted run resumes where it stopped
(:mod:`~decpomdp.engine.folder`). The order of completion never enters a result: a
cell's seeds come from its content. Both parse their TOML files' head alike
(:mod:`~decpomdp.engine.spec`).
"""

from decpomdp.engine.backends import (
    BACKENDS,
    RAY_EXTRA,
    Backend,
    LocalBackend,
    RayBackend,
    make_backend,
    run_cell,
)
from decpomdp.engine.cells import Task, canonical_json, cell_key, resolve_task, set_threads
from decpomdp.engine.folder import (
    cell_failures,
    dump_record,
    locked,
    read_finished,
    results_folder,
    write_record,
)
from decpomdp.engine.spec import Fail, read_head

__all__ = [
    "Backend",
    "LocalBackend",
    "RayBackend",
    "make_backend",
    "run_cell",
    "BACKENDS",
    "RAY_EXTRA",
    "Task",
    "canonical_json",
    "cell_key",
    "resolve_task",
    "set_threads",
    "locked",
    "results_folder",
    "cell_failures",
    "read_finished",
    "dump_record",
    "write_record",
    "read_head",
    "Fail",
]
