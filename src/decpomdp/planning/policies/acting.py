"""Planner policies as :class:`decpomdp.policy.Policy`, and policy files of every kind.

Each class here drives one policy kind one episode at a time (reset / act /
observe), every agent from its own observations only (the deterministic finite-horizon
joint policies, :class:`~decpomdp.planning.policies.trees.JointPolicy` and
:class:`~decpomdp.planning.policies.trees.PolicyGraph`, are Policies themselves):

- :class:`ControllerPolicy` — stochastic finite-state controllers (``psi``
  action distributions, ``eta`` node transitions, ``iota`` start nodes);
- :class:`CountingPolicy` — the hand-written Dec-Tiger controllers of SPEC 7:
  each agent counts hear-left minus hear-right, opens the far door when the
  count reaches ``margin`` and then restarts its count (with ``reward_aware``,
  also when the shared reward shows that a door was opened).

Policy files are JSON objects with a ``"kind"`` (:func:`policy_record`,
:func:`policy_from_record`); :func:`save_policy_file` and
:func:`load_policy_file` are inverse to each other for every kind here and for
the kinds other planning modules register with :func:`register_kind`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from decpomdp._atomic import atomic_write_text
from decpomdp.errors import ConfigError
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph
from decpomdp.simulate import sample_index

__all__ = [
    "ControllerPolicy",
    "CountingPolicy",
    "policy_record",
    "policy_from_record",
    "save_policy_file",
    "load_policy_file",
    "register_kind",
    "record_kind",
]


class ControllerPolicy:
    """Stochastic finite-state controllers as a Policy.

    Parameters
    ----------
    psi : per agent ``(N_k, |A^k|)``: the action distribution of each node.
    eta : per agent ``(N_k, |Z^k|, N_k)``: the next node's distribution after each observation.
    iota : per agent ``(N_k,)``: the start node's distribution.

    Notes
    -----
    Actions are drawn with the uniforms :meth:`act` is given; start nodes and node
    transitions with the Generator :meth:`reset` is given (a fixed seed 0 without one).
    """

    def __init__(self, psi, eta, iota):
        self.psi = tuple(np.asarray(p, dtype=np.float64) for p in psi)
        self.eta = tuple(np.asarray(e, dtype=np.float64) for e in eta)
        self.iota = tuple(np.asarray(i, dtype=np.float64) for i in iota)
        if not len(self.psi) == len(self.eta) == len(self.iota):
            raise ConfigError("psi, eta and iota must have one entry per agent")
        for k, (p, e, i) in enumerate(zip(self.psi, self.eta, self.iota)):
            if p.ndim != 2 or e.ndim != 3 or i.ndim != 1 or not (
                p.shape[0] == e.shape[0] == e.shape[2] == i.shape[0]
            ):
                raise ConfigError(
                    f"agent {k}: psi {p.shape}, eta {e.shape}, iota {i.shape} do not describe "
                    "one controller (N, A), (N, Z, N), (N,)"
                )
        self.reset()

    @classmethod
    def from_result(cls, result: Any) -> ControllerPolicy:
        """From a :class:`~decpomdp.planning.controllers.planner.ControllerResult`."""
        return cls(result.psi, result.eta, result.iota)

    @property
    def n_agents(self) -> int:
        return len(self.psi)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._node = [sample_index(i, self._rng.random()) for i in self.iota]

    def act(self, u: np.ndarray) -> np.ndarray:
        return np.array(
            [sample_index(self.psi[k][self._node[k]], u[k]) for k in range(self.n_agents)],
            dtype=np.int64,
        )

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        for k in range(self.n_agents):
            row = self.eta[k][self._node[k], int(observations[k])]
            self._node[k] = sample_index(row, self._rng.random())


class CountingPolicy:
    """The counting controllers of SPEC 7 (Dec-Tiger), one per agent.

    Each agent listens and counts hear-left minus hear-right; when the count
    reaches ``+margin`` it opens the right door (the tiger is heard on the left),
    at ``-margin`` the left door, and restarts its count after opening. With
    ``reward_aware`` an agent also restarts when the shared reward differs from
    the reward of both agents listening (so a door was opened).

    Parameters
    ----------
    model : a model with Dec-Tiger's action names (``listen``, ``open-left``,
        ``open-right``) and observation names (``hear-left``, ``hear-right``) for every agent.
    margin : the count at which a door is opened (>= 1).
    reward_aware : restart on a reward that shows a door was opened.
    """

    def __init__(self, model: Any, margin: int = 3, reward_aware: bool = False):
        if not isinstance(margin, int | np.integer) or margin < 1:
            raise ConfigError(f"margin must be an integer >= 1, got {margin!r}")
        self.margin, self.reward_aware = int(margin), bool(reward_aware)
        self._acts, self._obs = [], []
        for k in range(model.n_agents):
            a_names, z_names = list(model.action_names[k]), list(model.observation_names[k])
            try:
                self._acts.append(tuple(a_names.index(x) for x in ("listen", "open-left",
                                                                   "open-right")))
                self._obs.append(tuple(z_names.index(x) for x in ("hear-left", "hear-right")))
            except ValueError:
                raise ConfigError(
                    f"counting controllers need Dec-Tiger's names; agent {k} of {model.name!r} "
                    f"has actions {a_names} and observations {z_names}"
                ) from None
        flat = model.flatten()
        listen = int(sum(self._acts[k][0] * int(np.prod(flat.n_actions[k + 1 :]))
                         for k in range(flat.n_agents)))
        rewards = np.unique(flat.R[listen])
        if rewards.size != 1:
            raise ConfigError("counting controllers: listening must give one reward in every state")
        self._listen_reward = float(rewards[0])
        self.reset()

    @property
    def n_agents(self) -> int:
        return len(self._acts)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self._count = [0] * self.n_agents

    def act(self, u: np.ndarray) -> np.ndarray:
        out = np.empty(self.n_agents, dtype=np.int64)
        for k, c in enumerate(self._count):
            listen, open_left, open_right = self._acts[k]
            out[k] = open_right if c >= self.margin else open_left if c <= -self.margin else listen
        return out

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        door_opened = self.reward_aware and abs(float(reward) - self._listen_reward) > 1e-9
        for k in range(self.n_agents):
            if int(actions[k]) != self._acts[k][0] or door_opened:
                self._count[k] = 0  # a door was opened: the tiger is placed anew
                continue
            left, right = self._obs[k]
            z = int(observations[k])
            self._count[k] += 1 if z == left else -1 if z == right else 0


# -- policy files ------------------------------------------------------------------------------

_WRITERS: dict[type, Callable[[Any], dict[str, Any]]] = {}
_READERS: dict[str, Callable[[dict[str, Any], Any], Any]] = {}


def register_kind(
    kind: str,
    cls: type,
    to_record: Callable[[Any], dict[str, Any]],
    from_record: Callable[[dict[str, Any], Any], Any],
) -> None:
    """Make policies of class ``cls`` savable as ``kind`` (``from_record(record, model)``)."""
    _WRITERS[cls] = lambda p: {"kind": kind, **to_record(p)}
    _READERS[kind] = from_record


def _tree_from_record(record: dict[str, Any], model: Any) -> JointPolicy | PolicyGraph:
    data = record["policy"]
    return PolicyGraph.from_dict(data) if "graph" in data else JointPolicy.from_dict(data)


# planners return the tables and graphs themselves (they are Policies)
for _cls in (JointPolicy, PolicyGraph):
    register_kind("policy-tree", _cls, lambda p: {"policy": p.to_dict()}, _tree_from_record)
register_kind(
    "controllers",
    ControllerPolicy,
    lambda p: {
        "psi": [x.tolist() for x in p.psi],
        "eta": [x.tolist() for x in p.eta],
        "iota": [x.tolist() for x in p.iota],
    },
    lambda rec, model: ControllerPolicy(
        *(rec.get("controllers", rec)[key] for key in ("psi", "eta", "iota"))
    ),
)
register_kind(
    "counting",
    CountingPolicy,
    lambda p: {"margin": p.margin, "reward_aware": p.reward_aware},
    lambda rec, model: CountingPolicy(model, rec["margin"], rec["reward_aware"]),
)


def policy_record(policy: Any, model: Any | None = None) -> dict[str, Any]:
    """The JSON record of ``policy`` (``kind`` first), with the model's name, content hash and
    discount (the discount it is evaluated at by default)."""
    writer = _WRITERS.get(type(policy))
    if writer is None:
        raise ConfigError(
            f"no policy file format for {type(policy).__name__}; known: "
            f"{', '.join(sorted(_READERS))}"
        )
    record = writer(policy)
    if model is not None:
        record["model"] = model.name
        record["model_hash"] = model.content_hash()
        record.setdefault("discount", float(model.discount))
    return record


def record_kind(record: dict[str, Any]) -> str | None:
    """The ``kind`` of a policy record; files of ``decpomdp plan --save`` name none, their
    ``method`` says it (controllers: a ``"controllers"`` entry)."""
    if "kind" in record:
        return record["kind"]
    if "controllers" in record:
        return "controllers"
    if record.get("method") == "mbdp":
        return "mbdp"
    if "policy" in record:
        return "policy-tree"
    return None


def policy_from_record(record: dict[str, Any], model: Any | None = None) -> Any:
    """The policy a :func:`policy_record` describes (``model`` is needed by some kinds)."""
    kind = record_kind(record)
    if kind not in _READERS:
        raise ConfigError(
            f"unknown policy kind {kind!r}; known: {', '.join(sorted(_READERS))}"
        )
    if model is not None and record.get("model_hash") not in (None, model.content_hash()):
        raise ConfigError(
            f"this {kind} policy was made for model "
            f"{record.get('model', record.get('problem'))!r} with other arrays "
            f"than {model.name!r} (content hashes differ)"
        )
    return _READERS[kind](record, model)


def save_policy_file(path: str | os.PathLike, policy: Any, model: Any | None = None) -> None:
    """Write ``policy`` as a JSON policy file, atomically."""
    atomic_write_text(path, json.dumps(policy_record(policy, model), indent=1) + "\n")


def load_policy_file(path: str | os.PathLike, model: Any | None = None) -> Any:
    """Read a policy file written by :func:`save_policy_file` (any registered kind)."""
    try:
        with open(path) as handle:
            record = json.load(handle)
    except ValueError as error:
        raise ConfigError(f"{path}: not a JSON policy file ({error})") from None
    if not isinstance(record, dict) or record_kind(record) is None:
        raise ConfigError(f"{path}: a policy file is a JSON object with a 'kind'")
    return policy_from_record(record, model)
