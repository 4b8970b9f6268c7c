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

__all__ = ["train", "available", "missing_reason", "refuses", "action_sets_differ",
           "MISSING_EXTRA", "ALGORITHMS", "MAX_STATES"]

#: What to install when BenchMARL is missing.
MISSING_EXTRA = "pip install -e '.[marl]'"
#: The algorithms :func:`train` runs.
ALGORITHMS = ("ippo", "mappo", "qmix")
#: The largest model trained by default: the state one-hot of MAPPO's critic and QMIX's
#: mixer, and the flat model the environment steps (twoCorridors_2's 6,561 states hold 3.1 GB).
MAX_STATES = 2500


def missing_reason() -> str | None:
    """Why the MARL rows cannot run here (a package of the extra is missing), or ``None``."""
    for name in ("benchmarl", "torchrl", "tensordict", "torch"):
        if importlib.util.find_spec(name) is None:
            return f"the [marl] extra is not installed ({name} is missing): {MISSING_EXTRA}"
    return None


def action_sets_differ(model: Any) -> str | None:
    """Why one policy network cannot serve every agent of ``model`` (their action sets
    differ), or ``None``."""
    if len(set(model.n_actions)) != 1:
        return (f"the agents have {tuple(model.n_actions)} actions; the MARL rows share one "
                "policy network between the agents, which needs one action set")
    return None


def refuses(model: Any, max_states: int = MAX_STATES) -> str | None:
    """Why a MARL row cannot train on ``model`` here, from its sizes and the installed
    packages alone, or ``None``."""
    reason = missing_reason()
    if reason is not None:
        return reason
    if int(model.n_states) > max_states:
        return (f"{model.n_states} states: over this row's max_states {max_states} (the "
                "critic's state one-hot and the flat model the environment steps)")
    return action_sets_differ(model)


def available() -> bool:
    """Whether the ``[marl]`` extra is installed."""
    return missing_reason() is None


def train(model: Any, algorithm: str = "mappo", *, frames: int, horizon: int = 50,
          discount: float | None = None, seed: int = 0, settings: dict | None = None,
          greedy: bool = False, progress: bool = False, folder: Any = None,
          memory_limit: int | str = "8G"):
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
                      folder=folder, memory_limit=memory_limit)
