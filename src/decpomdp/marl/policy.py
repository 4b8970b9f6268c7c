"""The decentralized policy extracted from a trained BenchMARL actor (plain NumPy).

BenchMARL's recurrent actor is one network shared by every agent: a GRU over the agent's
input (:class:`~decpomdp.marl.env.Features`: its own last observation and action, its id,
the time), then an MLP to one output per action: logits (IPPO, MAPPO) or utilities (QMIX).
:class:`MarlPolicy` holds the same weights as NumPy arrays and runs the same equations
(torch's ``GRUCell``), one agent at a time, each on its own history only, so that
:func:`decpomdp.evaluation.evaluate` scores it as every other policy: the test runs'
uniforms come from NumPy Generators and no torch is needed to run it.

GRU cell (torch's gate order ``r, z, n``)::

    r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
    z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
    n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
    h' = (1 - z) * n + z * h
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from decpomdp.marl.env import Features
from decpomdp.simulate import sample_index

__all__ = ["MarlPolicy", "GruLayer", "ACTIVATIONS"]

#: The MLP activations the policy runs, by torch's class name.
ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
    "Sigmoid": lambda x: 1.0 / (1.0 + np.exp(-x)),
    "Identity": lambda x: x,
}


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


@dataclass(frozen=True)
class GruLayer:
    """One GRU cell's weights: ``W_ih (3h, in)``, ``W_hh (3h, h)``, biases ``(3h,)``."""

    W_ih: np.ndarray
    W_hh: np.ndarray
    b_ih: np.ndarray
    b_hh: np.ndarray

    def __call__(self, x: np.ndarray, h: np.ndarray) -> np.ndarray:
        """``h'`` for rows ``x (R, in)``, ``h (R, hidden)``."""
        gi = x @ self.W_ih.T + self.b_ih
        gh = h @ self.W_hh.T + self.b_hh
        size = h.shape[-1]
        r = _sigmoid(gi[:, :size] + gh[:, :size])
        z = _sigmoid(gi[:, size:2 * size] + gh[:, size:2 * size])
        n = np.tanh(gi[:, 2 * size:] + r * gh[:, 2 * size:])
        return (1.0 - z) * n + z * h


class MarlPolicy:
    """A trained shared recurrent actor as a :class:`decpomdp.policy.Policy`.

    Agent ``k``'s internal state is its GRU state, its last own observation and action and
    the step count; :meth:`observe` writes ``observations[k]`` and ``actions[k]`` into
    agent ``k``'s state only.

    Parameters
    ----------
    features : the input layout the actor was trained on.
    gru : the GRU layers, first to last.
    mlp : the MLP after the GRU: ``("linear", W, b)`` and ``(activation name,)`` steps.
    head : ``"categorical"`` (sample the softmax of the outputs with the agent's uniform,
        or take its argmax when ``greedy``) or ``"greedy"`` (QMIX: argmax of the utilities).
    greedy : act by the argmax for a categorical head (BenchMARL's deterministic mode).
    """

    def __init__(self, features: Features, gru: list[GruLayer], mlp: list[tuple],
                 head: str, greedy: bool = False) -> None:
        if head not in ("categorical", "greedy"):
            raise ValueError(f"head must be 'categorical' or 'greedy', got {head!r}")
        for step in mlp:
            if step[0] != "linear" and step[0] not in ACTIVATIONS:
                raise ValueError(f"unsupported MLP step {step[0]!r}")
        self.features = features
        self.gru = list(gru)
        self.mlp = list(mlp)
        self.head = head
        self.greedy = bool(greedy) or head == "greedy"
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return self.features.n_agents

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Every agent back to the start: zero GRU state, no observation or action yet."""
        n = self.n_agents
        self._h = [np.zeros((n, layer.W_hh.shape[1])) for layer in self.gru]
        self._last_obs: list[int | None] = [None] * n
        self._last_action: list[int | None] = [None] * n
        self._t = 0
        self._pending: list[np.ndarray] | None = None

    def outputs(self, k: int) -> tuple[np.ndarray, list[np.ndarray]]:
        """Agent ``k``'s outputs (logits or utilities) for its next action and its next GRU
        states, one per layer, from its own state only (nothing is changed)."""
        x = self.features.encode(k, self._t, self._last_obs[k], self._last_action[k])
        x = x.astype(np.float64)[None, :]
        hs = []
        for layer, h in zip(self.gru, self._h):
            x = layer(x, h[k:k + 1])
            hs.append(x[0])
        for step in self.mlp:
            x = x @ step[1].T + step[2] if step[0] == "linear" else ACTIVATIONS[step[0]](x)
        return x[0], hs

    def act(self, u: np.ndarray) -> np.ndarray:
        """``(n,)`` actions; agent ``k`` samples with ``u[k]`` (inverse CDF) or takes the argmax."""
        pending = [np.zeros_like(h) for h in self._h]
        actions = np.empty(self.n_agents, dtype=np.int64)
        for k in range(self.n_agents):
            out, hs = self.outputs(k)
            for i, h in enumerate(hs):
                pending[i][k] = h
            if self.greedy:
                actions[k] = int(np.argmax(out))
            else:
                p = np.exp(out - out.max())
                actions[k] = sample_index(p / p.sum(), float(u[k]))
        self._pending = pending
        return actions

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Agent ``k`` moves to the GRU state of the step it acted in and keeps
        ``actions[k]`` and ``observations[k]``."""
        if self._pending is None:  # observe without act: the step's states are computed here
            self._pending = [np.zeros_like(h) for h in self._h]
            for k in range(self.n_agents):
                for i, h in enumerate(self.outputs(k)[1]):
                    self._pending[i][k] = h
        self._h, self._pending = self._pending, None
        for k in range(self.n_agents):
            self._last_action[k] = int(actions[k])
            self._last_obs[k] = int(observations[k])
        self._t += 1

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The weights as named arrays (``numpy.savez`` them)."""
        out: dict[str, np.ndarray] = {}
        for i, layer in enumerate(self.gru):
            for name in ("W_ih", "W_hh", "b_ih", "b_hh"):
                out[f"gru{i}.{name}"] = getattr(layer, name)
        for i, step in enumerate(self.mlp):
            if step[0] == "linear":
                out[f"mlp{i}.W"], out[f"mlp{i}.b"] = step[1], step[2]
        return out
