"""decpomdp.envs without the envs extra: a clear error naming ``decpomdp[envs]``."""

from __future__ import annotations

import sys

import pytest


def test_missing_pettingzoo_names_the_extra(monkeypatch):
    import decpomdp.envs as envs

    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # makes `import pettingzoo` fail
    with pytest.raises(ImportError, match=r"decpomdp\[envs\]"):
        envs.parallel_env("dectiger")


def test_core_does_not_import_pettingzoo():
    import subprocess

    code = "import decpomdp, decpomdp.envs, sys; print('pettingzoo' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
