"""IPPO, MAPPO and QMIX from BenchMARL on any decpomdp model (the optional ``[marl]`` extra).

:func:`train` trains one of BenchMARL's algorithms, with recurrent (GRU) policies shared by
the agents, for a number of environment steps, and returns a
:class:`~decpomdp.marl.experiment.MarlResult` whose ``policy`` is a decentralized
:class:`decpomdp.policy.Policy`: :func:`decpomdp.evaluation.evaluate` scores it like any
other. BenchMARL, TorchRL and torch are imported only when a model is trained::

    pip install -e '.[marl]'

Centralized training, decentralized execution: MAPPO's critic and QMIX's mixer see the
model's state while training; the agents' policies see their own observations and actions.
docs/guide/marl.md has the guide.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from decpomdp.errors import ConfigError

__all__ = ["train", "available", "missing_reason", "MISSING_EXTRA", "ALGORITHMS"]

#: What to install when BenchMARL is missing.
MISSING_EXTRA = "pip install -e '.[marl]'"
#: The algorithms :func:`train` runs.
ALGORITHMS = ("ippo", "mappo", "qmix")


def missing_reason() -> str | None:
    """Why the MARL rows cannot run here (a package of the extra is missing), or ``None``."""
    for name in ("benchmarl", "torchrl", "tensordict", "torch"):
        if importlib.util.find_spec(name) is None:
            return f"the [marl] extra is not installed ({name} is missing): {MISSING_EXTRA}"
    return None


def available() -> bool:
    """Whether the ``[marl]`` extra is installed."""
    return missing_reason() is None


def train(model: Any, algorithm: str = "mappo", *, frames: int, horizon: int = 50,
          discount: float | None = None, seed: int = 0, settings: dict | None = None,
          greedy: bool = False, progress: bool = False, folder: Any = None):
    """Train BenchMARL's ``algorithm`` (``ippo``, ``mappo``, ``qmix``) on ``model``.

    ``model`` is a model or a name or path :func:`decpomdp.load` accepts; ``frames``
    environment steps (one step of the model, every agent acting); episodes of
    ``horizon`` steps; ``discount`` defaults to the model's. The other arguments are
    :func:`decpomdp.marl.experiment.train_marl`'s. A :class:`~decpomdp.errors.ConfigError`
    says what to install when the extra is missing.
    """
    reason = missing_reason()
    if reason is not None:
        raise ConfigError(reason)
    if isinstance(model, str):
        from decpomdp.problems import load

        model = load(model)
    from decpomdp.marl.experiment import train_marl

    gamma = float(model.discount if discount is None else discount)
    return train_marl(model, algorithm, frames=frames, horizon=horizon, discount=gamma,
                      seed=seed, settings=settings, greedy=greedy, progress=progress,
                      folder=folder)
