"""What :func:`~decpomdp.learning.learn` returns, and how it is saved and loaded."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_open
from decpomdp.errors import ConfigError, DecPOMDPError
from decpomdp.learning.config import LearnerConfig

__all__ = ["LearnedOn", "LearnResult", "NonFiniteError", "QUANTITIES"]

#: What each non-finite check looks at.
QUANTITIES = {
    "theta": "theta (the policy scores b @ theta)",
    "v": "v (the critic's TD error delta)",
    "w": "w (the advantage estimate phi . w)",
    "theta_bar": "theta_bar (the average policy parameters)",
}

_ARRAYS = ("theta", "theta_bar", "v", "w", "wins", "losses", "impossible")


class NonFiniteError(DecPOMDPError, FloatingPointError):
    """A learner quantity became NaN or infinite; names the trial, step, agent and quantity."""

    def __init__(self, quantity: str, step: int, agent: int, trial: int | None = None,
                 end_of_block: bool = False):
        self.quantity, self.step, self.agent, self.trial = quantity, step, agent, trial
        self.end_of_block = end_of_block
        super().__init__(str(self))

    def __str__(self) -> str:
        when = f"by step {self.step}" if self.end_of_block else f"at step {self.step}"
        trial = "" if self.trial is None else f"trial {self.trial}, "
        return (
            f"{trial}agent {self.agent}: non-finite {QUANTITIES.get(self.quantity, self.quantity)} "
            f"{when}; the step sizes are probably too large for this model's rewards"
        )

    def __reduce__(self):
        return (type(self), (self.quantity, self.step, self.agent, self.trial, self.end_of_block))


@dataclass(eq=False)
class LearnedOn:
    """What the results of both learners record first: the run, and the model it learned on.

    ``config``: the learner's config; trial ``i`` (``first_trial <= i < first_trial +
    trials``) of ``seed`` is row ``i - first_trial``; ``engine``: ``"compiled"`` or
    ``"reference"``; ``model_name``, ``model_hash``: the model's name and
    :meth:`content_hash` (checked on load and evaluation).
    """

    config: Any
    steps: int
    seed: int
    first_trial: int
    trials: int
    engine: str
    model_name: str
    model_hash: str

    @property
    def trial_indices(self) -> np.ndarray:
        """``first_trial .. first_trial + trials - 1``."""
        return np.arange(self.first_trial, self.first_trial + self.trials)

    def check_model(self, model) -> None:
        """Raise :class:`ConfigError` unless ``model`` is the one these policies were learned on."""
        if model.content_hash() != self.model_hash:
            raise ConfigError(
                f"these policies were learned on model {self.model_name!r} "
                f"(hash {self.model_hash[:12]}), not on {model.name!r} "
                f"(hash {model.content_hash()[:12]})"
            )


@dataclass(eq=False)
class LearnResult(LearnedOn):
    """Learned parameters of ``trials`` independent trials (``K``) of ``n`` agents.

    Attributes
    ----------
    config : LearnerConfig
    steps, seed, first_trial, trials : int
        Trial ``i`` (``first_trial <= i < first_trial + trials``) is row ``i - first_trial``.
    engine : str
        ``"compiled"`` or ``"reference"``.
    model_name, model_hash : str
        The model's name and :meth:`content_hash` (checked on load and evaluation).
    model_discount : float
        The model's own discount (to reload a bundled problem as it was).
    discount : float
        The discount the learner used (``config.discount`` or the model's).
    theta, theta_bar, w : (K, n, S, A) float64
    v : (K, n, F) float64
    rewards : (K, steps) float32 or None
        The shared reward of every learning step (``record_rewards=True``).
    wins, losses, impossible : (K, n) int64
        WoLF comparisons won and lost; impossible-observation events (SPEC 5).
    seconds : float
        Wall time of the learning run.
    version : str
        ``decpomdp.__version__`` that produced it.
    selection : dict or None
        With ``config.candidates > 1`` (:mod:`decpomdp.learning.selection`): how each
        trial's policy was chosen (``candidates``, ``runs``, ``run_steps``,
        ``candidate_steps``, ``seed`` of the candidates' streams, ``chosen (K,)`` and
        ``scores (K, candidates)`` the selection runs' means); ``steps`` is then the whole
        budget of a trial, learning and selection runs together. ``None`` otherwise.
    """

    config: LearnerConfig
    model_discount: float
    discount: float
    theta: np.ndarray
    theta_bar: np.ndarray
    v: np.ndarray
    w: np.ndarray
    rewards: np.ndarray | None
    wins: np.ndarray
    losses: np.ndarray
    impossible: np.ndarray
    seconds: float
    version: str = ""
    selection: dict | None = None

    @property
    def n_agents(self) -> int:
        return int(self.theta.shape[1])

    def metadata(self) -> dict:
        """The JSON-ready description stored next to the arrays."""
        return {
            "format": "decpomdp.LearnResult/1",
            "config": self.config.to_dict(),
            "steps": self.steps,
            "seed": self.seed,
            "first_trial": self.first_trial,
            "trials": self.trials,
            "engine": self.engine,
            "model_name": self.model_name,
            "model_hash": self.model_hash,
            "model_discount": self.model_discount,
            "discount": self.discount,
            "seconds": self.seconds,
            "version": self.version,
            "selection": self.selection,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``.npz`` (arrays plus a ``metadata`` JSON string) atomically; returns the path."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        if self.rewards is not None:
            arrays["rewards"] = self.rewards
        arrays["metadata"] = np.array(json.dumps(self.metadata()))
        with atomic_open(path, "wb") as handle:
            np.savez(handle, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, model=None) -> LearnResult:
        """Read a file written by :meth:`save`.

        ``model``: if given, its ``content_hash()`` must equal the saved one,
        else :class:`ConfigError` (policies are only meaningful for their model).
        """
        with np.load(path, allow_pickle=False) as data:
            if "metadata" not in data:
                raise ConfigError(f"{path}: not a decpomdp LearnResult file (no metadata)")
            meta = json.loads(str(data["metadata"]))
            arrays = {name: data[name].copy() for name in _ARRAYS}
            rewards = data["rewards"].copy() if "rewards" in data else None
        if model is not None and model.content_hash() != meta["model_hash"]:
            raise ConfigError(
                f"{path}: the policies were learned on model {meta['model_name']!r} "
                f"(hash {meta['model_hash'][:12]}), not on {model.name!r} "
                f"(hash {model.content_hash()[:12]})"
            )
        return cls(
            config=LearnerConfig.from_dict(meta["config"]),
            steps=int(meta["steps"]),
            seed=int(meta["seed"]),
            first_trial=int(meta["first_trial"]),
            trials=int(meta["trials"]),
            engine=str(meta["engine"]),
            model_name=str(meta["model_name"]),
            model_hash=str(meta["model_hash"]),
            model_discount=float(meta["model_discount"]),
            discount=float(meta["discount"]),
            rewards=rewards,
            seconds=float(meta["seconds"]),
            version=str(meta.get("version", "")),
            selection=meta.get("selection"),
            **arrays,
        )
