"""The package's top-level API (issue 22): complete, the very objects of the home modules, lazy.

``import decpomdp`` gives the verbs (load, learn, plan, evaluate) and their types; the
learner, the planners and the evaluation are imported on first use of one of their names
(PEP 562), so that the import stays fast: a fresh interpreter that only imports the
package has imported neither numba nor the planning and learning packages.
"""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import decpomdp
import decpomdp.evaluation
import decpomdp.learning
import decpomdp.planning

ROOT = Path(__file__).resolve().parents[1]

#: Each public name and the module that defines it.
HOMES = {
    "__version__": "decpomdp._version",
    "DecPOMDP": "decpomdp.models.decpomdp",
    "TIDecPOMDP": "decpomdp.models.ti",
    "load": "decpomdp.problems",
    "available": "decpomdp.problems",
    "learn": "decpomdp.learning.learner",
    "LearnerConfig": "decpomdp.learning.config",
    "learn_factored": "decpomdp.learning.factored",
    "FactoredConfig": "decpomdp.learning.factored",
    "plan": "decpomdp.planning.registry",
    "PLANNERS": "decpomdp.planning.registry",
    "PlanResult": "decpomdp.planning.result",
    "Budget": "decpomdp.budget",
    "gmaa_ice": "decpomdp.planning.exact.gmaa",
    "jesp": "decpomdp.planning.local.jesp",
    "brute_force": "decpomdp.planning.exact.bruteforce",
    "mbdp": "decpomdp.planning.mbdp.planner",
    "optimize_controllers": "decpomdp.planning.controllers.planner",
    "pomdp_bound": "decpomdp.planning.relaxations.pomdp",
    "finite_horizon_mmdp": "decpomdp.planning.relaxations.mmdp",
    "solve_mmdp": "decpomdp.planning.relaxations.mmdp",
    "evaluate": "decpomdp.evaluation.policies",
    "Policy": "decpomdp.policy",
    "DecPOMDPError": "decpomdp.errors",
    "ModelError": "decpomdp.errors",
    "ParseError": "decpomdp.errors",
    "ProblemNotFound": "decpomdp.errors",
    "ConfigError": "decpomdp.errors",
}


def test_all_lists_the_issue_22_api_and_nothing_twice():
    assert len(decpomdp.__all__) == len(set(decpomdp.__all__))
    assert set(decpomdp.__all__) == set(HOMES)


@pytest.mark.parametrize("name", sorted(HOMES))
def test_every_public_name_is_the_object_of_its_home_module(name):
    home = importlib.import_module(HOMES[name])
    assert getattr(decpomdp, name) is getattr(home, name)
    # ``from decpomdp import name`` goes through the same path
    namespace: dict = {}
    exec(f"from decpomdp import {name}", namespace)
    assert namespace[name] is getattr(home, name)


def test_the_public_names_are_the_subpackages_public_names():
    for package in (decpomdp.learning, decpomdp.planning, decpomdp.evaluation):
        for name in set(package.__all__) & set(decpomdp.__all__):
            assert getattr(package, name) is getattr(decpomdp, name), (package.__name__, name)


def test_dir_lists_every_public_name():
    assert set(decpomdp.__all__) <= set(dir(decpomdp))


def test_an_unknown_name_raises_attribute_error_and_submodules_still_import():
    with pytest.raises(AttributeError, match="no_such_name"):
        decpomdp.no_such_name  # noqa: B018
    assert not hasattr(decpomdp, "no_such_name")
    # the import system falls back to the submodule when __getattr__ says AttributeError
    from decpomdp import simulate

    assert simulate is sys.modules["decpomdp.simulate"]


def test_the_planners_in_the_package_are_the_registry_s():
    assert decpomdp.PLANNERS["exact"].function is decpomdp.gmaa_ice


def test_learning_all_holds_the_factored_learner_and_presets():
    for name in ("learn", "LearnerConfig", "LearnResult", "learn_factored", "FactoredConfig"):
        assert name in decpomdp.learning.__all__
    for name in ("PRESETS", "get_preset", "FactoredResult", "evaluate_factored"):
        assert name in decpomdp.learning.__all__
    for name in decpomdp.learning.__all__:
        assert hasattr(decpomdp.learning, name), name


_PROBE = """
import json, sys
import decpomdp
loaded = sorted(m for m in sys.modules
                if m.split(".")[0] in ("numba", "scipy")
                or m.startswith(("decpomdp.planning", "decpomdp.learning", "decpomdp.evaluation",
                                 "decpomdp._kernels", "decpomdp.sweeps", "decpomdp.envs")))
before = "decpomdp.planning" in sys.modules
decpomdp.plan  # first use imports it
print(json.dumps({"loaded": loaded, "before": before,
                  "after": "decpomdp.planning" in sys.modules}))
"""


def test_import_decpomdp_is_lazy_in_a_fresh_interpreter():
    src = str(ROOT / "src")
    out = subprocess.run(
        [sys.executable, "-c", _PROBE],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin"},
    )
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["loaded"] == [], report["loaded"]
    assert report["before"] is False
    assert report["after"] is True


def test_the_package_ships_py_typed():
    assert (ROOT / "src" / "decpomdp" / "py.typed").is_file()


def test_citation_and_license_agree_with_the_package():
    citation = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(r"^cff-version: 1\.2\.0$", citation, re.M)
    assert re.search(rf"^version: {re.escape(decpomdp.__version__)}$", citation, re.M)
    assert re.search(r"^license: MIT$", citation, re.M)
    assert "Exploiting locality of interactions using a policy-gradient approach" in citation
    license_text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert license_text.startswith("MIT License")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"] == "MIT"
    assert project["version"] == decpomdp.__version__
