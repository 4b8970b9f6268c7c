"""The flat Dec-POMDP model (SPEC section 1)."""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field

import numpy as np

from decpomdp.models.joint import joint_components, n_joint
from decpomdp.models.validation import (
    ModelError,
    check_distributions,
    check_finite,
    check_shape,
)

__all__ = ["DecPOMDP", "default_names", "per_agent_default_names", "joint_names", "freeze",
           "replace_discount"]


def freeze(array: np.ndarray | None, dtype: type = np.float64) -> np.ndarray | None:
    """A read-only, C-contiguous ``dtype`` array with the values of ``array``.

    A writeable input is copied, so the model cannot change under its owner's
    hands; an input that is already read-only, C-contiguous and of ``dtype``
    is shared as is (readers hand over their freshly built arrays that way,
    which saves copying the 0.5 GB arrays of the largest benchmark files).
    ``None`` stays ``None``.
    """
    if array is None:
        return None
    if (
        isinstance(array, np.ndarray)
        and not array.flags.writeable
        and array.flags.c_contiguous
        and array.dtype == dtype
    ):
        return array
    out: np.ndarray = np.array(array, dtype=dtype, order="C", copy=True)
    out.flags.writeable = False
    return out


def default_names(prefix: str, count: int) -> tuple[str, ...]:
    """``(prefix0, prefix1, ...)``: names for unnamed states, actions or observations."""
    return tuple(f"{prefix}{i}" for i in range(count))


def per_agent_default_names(prefix: str, counts: tuple[int, ...]) -> tuple[tuple[str, ...], ...]:
    """One :func:`default_names` tuple per agent: ``counts[k]`` names for agent ``k``."""
    return tuple(default_names(prefix, n) for n in counts)


def replace_discount(model, discount: float | None):
    """``model`` (a dataclass model) with another discount, not validated again.

    The copy is ``dataclasses.replace(model, discount=..., validate=False)``;
    ``None``, or the model's own discount, returns ``model`` itself.
    """
    if discount is None or float(discount) == model.discount:
        return model
    return dataclasses.replace(model, discount=float(discount), validate=False)


def joint_names(names: tuple[tuple[str, ...], ...], index: int) -> str:
    """Name of joint element ``index``: the individual names joined by spaces."""
    sizes = [len(n) for n in names]
    return " ".join(names[k][c] for k, c in enumerate(joint_components(index, sizes)))


def _check_names(what: str, names: tuple[str, ...], count: int) -> None:
    if len(names) != count:
        raise ModelError(f"{what}: {len(names)} names given for {count} elements")


@dataclass(frozen=True, eq=False)
class DecPOMDP:
    """A Dec-POMDP over flat joint indices (SPEC 1).

    Attributes
    ----------
    n_actions : tuple of int
        ``|A^k|`` for each agent ``k``; joint actions are indexed last agent fastest.
    n_observations : tuple of int
        ``|Z^k|`` for each agent.
    T : (n_joint_actions, n_states, n_states) float64
        ``T[a, s, s'] = P(s' | s, a)``.
    O : (n_joint_actions, n_states, n_joint_observations) float64
        ``O[a, s', z] = P(z | a, s')``, the joint observation after reaching ``s'``.
    R : (n_joint_actions, n_states) float64
        Shared reward, expected over the step's outcome (what planners use).
    b0 : (n_states,) float64
        Start distribution.
    discount : float
        ``gamma``.
    R_next : (n_joint_actions, n_states, n_states) float64 or None
        Realized reward ``r(a, s, s')`` when the model's rewards depend on the end
        state; ``R`` is then its expectation under ``T``.
    R_obs : (n_joint_actions, n_states, n_states, n_joint_observations) float64 or None
        Realized reward ``r(a, s, s', z)`` when rewards also depend on the observation.
    state_names, action_names, observation_names
        Names; defaults ``s0..``, ``a0..``, ``o0..``. Action and observation names
        are one tuple per agent.
    name : str
        A label (the problem's or file's name).
    validate : bool
        Check shapes, finiteness and distributions on construction (default True).
        Turn off only for syntax-only files such as ``example.dpomdp``.
    """

    n_actions: tuple[int, ...]
    n_observations: tuple[int, ...]
    T: np.ndarray
    O: np.ndarray
    R: np.ndarray
    b0: np.ndarray
    discount: float
    R_next: np.ndarray | None = None
    R_obs: np.ndarray | None = None
    state_names: tuple[str, ...] = ()
    action_names: tuple[tuple[str, ...], ...] = ()
    observation_names: tuple[tuple[str, ...], ...] = ()
    name: str = "model"
    validate: bool = field(default=True, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_actions", tuple(int(n) for n in self.n_actions))
        set_(self, "n_observations", tuple(int(n) for n in self.n_observations))
        if len(self.n_actions) != len(self.n_observations) or not self.n_actions:
            raise ModelError(
                f"n_actions {self.n_actions} and n_observations {self.n_observations} "
                "must name the same, non-zero number of agents"
            )
        for what in ("T", "O", "R", "b0", "R_next", "R_obs"):
            set_(self, what, freeze(getattr(self, what)))
        set_(self, "discount", float(self.discount))
        S = self.T.shape[1] if self.T.ndim == 3 else 0
        if not self.state_names:
            set_(self, "state_names", default_names("s", S))
        if not self.action_names:
            set_(self, "action_names", per_agent_default_names("a", self.n_actions))
        if not self.observation_names:
            set_(self, "observation_names", per_agent_default_names("o", self.n_observations))
        set_(self, "state_names", tuple(self.state_names))
        set_(self, "action_names", tuple(tuple(n) for n in self.action_names))
        set_(self, "observation_names", tuple(tuple(n) for n in self.observation_names))
        if self.validate:
            self._validate()

    # -- sizes -------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        """Number of agents ``n``."""
        return len(self.n_actions)

    @property
    def n_states(self) -> int:
        """``|S|``."""
        return int(self.T.shape[1])

    @property
    def n_joint_actions(self) -> int:
        """``|A| = prod_k |A^k|``."""
        return n_joint(self.n_actions)

    @property
    def n_joint_observations(self) -> int:
        """``|Z| = prod_k |Z^k|``."""
        return n_joint(self.n_observations)

    @property
    def is_transition_independent(self) -> bool:
        """Flat models carry no factorisation (see :class:`TIDecPOMDP`)."""
        return False

    # -- derived quantities -----------------------------------------------
    def flatten(self) -> DecPOMDP:
        """The flat model itself."""
        return self

    def expected_next(self, values: np.ndarray) -> np.ndarray:
        """``E[values(s') | s, a]`` for every ``(a, s)``: ``T @ values``, shape ``(A, S)``."""
        return self.T @ values

    def realized_reward(self) -> np.ndarray:
        """Reward of an outcome by end state, ``(n_joint_actions, n_states, n_states)``.

        ``R_next`` where the model has it, else ``R`` broadcast over end states.
        (Observation-dependent rewards are in ``R_obs``.)
        """
        if self.R_next is not None:
            return self.R_next
        return np.broadcast_to(self.R[:, :, None], self.T.shape)

    def with_discount(self, discount: float | None) -> DecPOMDP:
        """A copy with another discount (``None``: unchanged); see :func:`replace_discount`."""
        return replace_discount(self, discount)

    def joint_action_name(self, a: int) -> str:
        """Name of joint action ``a``, for example ``"listen open-left"``."""
        return joint_names(self.action_names, a)

    def joint_observation_name(self, z: int) -> str:
        """Name of joint observation ``z``."""
        return joint_names(self.observation_names, z)

    def content_hash(self) -> str:
        """SHA-256 of the model's sizes, arrays and discount (identifies saved policies' model)."""
        h = hashlib.sha256()
        h.update(repr((self.n_actions, self.n_observations, self.discount)).encode())
        for array in (self.T, self.O, self.R, self.b0, self.R_next, self.R_obs):
            h.update(b"-" if array is None else np.ascontiguousarray(array).tobytes())
        return h.hexdigest()

    # -- validation --------------------------------------------------------
    def _validate(self) -> None:
        A, Z = self.n_joint_actions, self.n_joint_observations
        if self.T.ndim != 3:
            raise ModelError(f"T must have 3 axes (a, s, s'), got shape {self.T.shape}")
        S = self.T.shape[1]
        if S == 0:
            raise ModelError("the model has no states")
        check_shape("T", self.T, (A, S, S))
        check_shape("O", self.O, (A, S, Z))
        check_shape("R", self.R, (A, S))
        check_shape("b0", self.b0, (S,))
        if self.R_next is not None:
            check_shape("R_next", self.R_next, (A, S, S))
            check_finite("R_next", self.R_next, ("a", "s", "s'"))
        if self.R_obs is not None:
            check_shape("R_obs", self.R_obs, (A, S, S, Z))
            check_finite("R_obs", self.R_obs, ("a", "s", "s'", "z"))
        if not 0.0 <= self.discount <= 1.0:
            raise ModelError(f"discount {self.discount} is outside [0, 1]")
        _check_names("state_names", self.state_names, S)
        for k in range(self.n_agents):
            _check_names(f"action_names[{k}]", self.action_names[k], self.n_actions[k])
            _check_names(
                f"observation_names[{k}]", self.observation_names[k], self.n_observations[k]
            )
        ja = [self.joint_action_name(a) for a in range(A)]
        check_distributions("T", self.T, ("a", "s"), (ja, self.state_names))
        check_distributions("O", self.O, ("a", "s'"), (ja, self.state_names))
        check_distributions("b0", self.b0[None, :], ("start",))
        check_finite("R", self.R, ("a", "s"))
