"""What holds with or without the [marl] extra: importing decpomdp imports no torch, the
suite's marl rows are validated, and without the extra they skip with what to install."""

from __future__ import annotations

import subprocess
import sys

import pytest

from decpomdp.errors import ConfigError
from decpomdp.marl import MISSING_EXTRA, available, train
from decpomdp.problems import load
from decpomdp.suite import parse_suite
from decpomdp.suite.tasks import skip_reason

ROW = """
[suite]
trials = 10
[criteria.paper]
horizon = 50
discount = 0.95
[problems.dectiger]
[methods.{name}]
kind = "marl"
{extra}
"""


def test_importing_decpomdp_imports_no_torch():
    code = ("import sys, decpomdp, decpomdp.marl, decpomdp.suite, decpomdp.cli; "
            "print(any(m in sys.modules for m in ('torch', 'benchmarl', 'torchrl', 'jax')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_marl_rows_are_validated():
    spec = parse_suite(ROW.format(name="mappo", extra="frames = 100\nseeds = 2"))
    assert spec.methods[0].kind == "marl" and spec.methods[0].sampled
    parse_suite(ROW.format(name="fast", extra='algorithm = "qmix"'))
    with pytest.raises(ConfigError, match="needs algorithm"):
        parse_suite(ROW.format(name="fast", extra=""))
    with pytest.raises(ConfigError, match="ippo | mappo | qmix"):
        parse_suite(ROW.format(name="ippo", extra='algorithm = "vdn"'))
    with pytest.raises(ConfigError, match="not an option"):
        parse_suite(ROW.format(name="ippo", extra="steps = 10"))
    with pytest.raises(ConfigError, match="table"):
        parse_suite(ROW.format(name="ippo", extra="model = 3"))


def test_too_large_models_are_skipped_with_the_reason():
    if not available():
        pytest.skip("without the extra the reason is the missing extra")
    reason = skip_reason(load("fireFighting_2_3_3"), "marl", {"max_states": 100}, 50, 0.95)
    assert "432 states" in reason
    assert skip_reason(load("dectiger"), "marl", {}, 50, 0.95) is None


@pytest.mark.skipif(available(), reason="the [marl] extra is installed")
def test_without_the_extra_rows_skip_and_train_says_what_to_install():
    reason = skip_reason(load("dectiger"), "marl", {}, 50, 0.95)
    assert MISSING_EXTRA in reason
    with pytest.raises(ConfigError, match=r"pip install -e '\.\[marl\]'"):
        train("dectiger", frames=10)
