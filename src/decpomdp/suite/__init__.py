"""The suite benchmark (SPEC 11): every bundled problem against every method, as data.

``decpomdp benchmark`` runs a suite file (:func:`load_suite`; the default,
``suite.toml`` here, covers every bundled problem but the syntax example at the paper's
criterion and the literature's), one JSON record per (problem, criterion, method), checks
them against each other and the known optima (:mod:`decpomdp.suite.checks`), and writes
the tables of docs/benchmarks.md (:mod:`decpomdp.suite.report`). ``decpomdp reproduce``
is the suite's methods (:mod:`decpomdp.suite.tasks`) on the paper's two problems, rendered
as the paper's Table 1 (:mod:`decpomdp.suite.table1`, :mod:`decpomdp.suite.ablations`).
Cells run on the cell engine the sweeps share (:mod:`decpomdp.engine`). A method kind of
one's own joins the suite through :func:`register_kind` (docs/extending.md).
"""

from decpomdp.suite.runner import SuiteOutcome, cells_of, default_out, run_suite
from decpomdp.suite.spec import (
    SuiteSpec,
    default_suite_path,
    load_suite,
    marl_suite_path,
    parse_suite,
    quick_suite_path,
)
from decpomdp.suite.tasks import register_kind, unregister_kind

__all__ = ["SuiteSpec", "SuiteOutcome", "load_suite", "parse_suite", "run_suite", "cells_of",
           "default_out", "default_suite_path", "quick_suite_path", "marl_suite_path",
           "register_kind", "unregister_kind"]
