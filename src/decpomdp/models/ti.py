"""Transition-independent Dec-POMDPs (SPEC 1): local transitions plus joint exceptions."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from decpomdp.models.decpomdp import (
    DecPOMDP,
    default_names,
    freeze,
    joint_names,
    per_agent_default_names,
    replace_discount,
)
from decpomdp.models.joint import component_table, n_joint
from decpomdp.models.validation import (
    ModelError,
    check_distributions,
    check_finite,
    check_shape,
)

__all__ = ["TIDecPOMDP", "kron_all"]


def kron_all(factors: list[np.ndarray]) -> np.ndarray:
    """``factors[0] ⊗ factors[1] ⊗ ...`` multiplied left to right (last factor fastest)."""
    out = factors[0]
    for f in factors[1:]:
        out = np.kron(out, f)
    return out


@dataclass(frozen=True, eq=False)
class TIDecPOMDP:
    """A transition-independent Dec-POMDP over the joint state space ``X = ×X^k`` (SPEC 1).

    ``T[a, x, y] = prod_k local_T[k][a^k, x^k, y^k]`` (product taken over agents
    in order), except in the rows ``exception_states``, where ``T[a, x, :] =
    exception_T[e, a, :]`` (the paper grid's reset). Observations are either
    joint (``O``, over the joint state) or local (``local_O``, so that
    ``O[a, y, z] = prod_k local_O[k][a^k, y^k, z^k]``: the ``.toi-dpomdp`` case).

    Attributes
    ----------
    local_T : tuple of (n_actions[k], n_local_states[k], n_local_states[k]) float64
    n_observations : tuple of int
    R : (n_joint_actions, n_states) float64
        Expected shared reward of a step.
    b0 : (n_states,) float64
        Joint start distribution.
    discount : float
    O : (n_joint_actions, n_states, n_joint_observations) float64 or None
    local_O : tuple of (n_actions[k], n_local_states[k], n_observations[k]) or None
    R_next : (n_joint_actions, n_states, n_states) float64 or None
        Realized reward by end state, where rewards depend on it.
    exception_states : (n_exceptions,) int64
        Joint states whose transition rows are not the product of the local models.
    exception_T : (n_exceptions, n_joint_actions, n_states) float64
        Their rows.
    local_state_names, action_names, observation_names, name, validate
        As in :class:`DecPOMDP`; joint state names are the local names joined by spaces.
    """

    local_T: tuple[np.ndarray, ...]
    n_observations: tuple[int, ...]
    R: np.ndarray
    b0: np.ndarray
    discount: float
    O: np.ndarray | None = None
    local_O: tuple[np.ndarray, ...] | None = None
    R_next: np.ndarray | None = None
    # None means "no exceptions"; __post_init__ replaces it by empty arrays
    exception_states: np.ndarray = None  # type: ignore[assignment]
    exception_T: np.ndarray = None  # type: ignore[assignment]
    local_state_names: tuple[tuple[str, ...], ...] = ()
    action_names: tuple[tuple[str, ...], ...] = ()
    observation_names: tuple[tuple[str, ...], ...] = ()
    name: str = "model"
    validate: bool = field(default=True, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "local_T", tuple(freeze(p) for p in self.local_T))
        if self.local_O is not None:
            set_(self, "local_O", tuple(freeze(o) for o in self.local_O))
        set_(self, "n_observations", tuple(int(n) for n in self.n_observations))
        for what in ("R", "b0", "O", "R_next", "exception_T"):
            set_(self, what, freeze(getattr(self, what)))
        if self.exception_states is None:
            set_(self, "exception_states", freeze(np.zeros(0), np.int64))
            S, A = self.n_states, self.n_joint_actions
            set_(self, "exception_T", freeze(np.zeros((0, A, S))))
        else:
            set_(self, "exception_states", freeze(self.exception_states, np.int64))
        set_(self, "discount", float(self.discount))
        if not self.local_state_names:
            set_(
                self,
                "local_state_names",
                tuple(default_names("x", n) for n in self.n_local_states),
            )
        if not self.action_names:
            set_(self, "action_names", per_agent_default_names("a", self.n_actions))
        if not self.observation_names:
            set_(self, "observation_names", per_agent_default_names("o", self.n_observations))
        if self.validate:
            self._validate()

    # -- sizes -------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return len(self.local_T)

    @property
    def n_actions(self) -> tuple[int, ...]:
        return tuple(int(p.shape[0]) for p in self.local_T)

    @property
    def n_local_states(self) -> tuple[int, ...]:
        """``|X^k|`` for each agent."""
        return tuple(int(p.shape[1]) for p in self.local_T)

    @property
    def n_states(self) -> int:
        return n_joint(self.n_local_states)

    @property
    def n_joint_actions(self) -> int:
        return n_joint(self.n_actions)

    @property
    def n_joint_observations(self) -> int:
        return n_joint(self.n_observations)

    @property
    def is_transition_independent(self) -> bool:
        return True

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(joint_names(self.local_state_names, x) for x in range(self.n_states))

    def joint_action_name(self, a: int) -> str:
        return joint_names(self.action_names, a)

    # -- joint arrays ------------------------------------------------------
    def joint_T(self) -> np.ndarray:
        """The flat transition model ``(n_joint_actions, n_states, n_states)``."""
        table = component_table(self.n_actions)
        T = np.empty((self.n_joint_actions, self.n_states, self.n_states))
        for a, comps in enumerate(table):
            T[a] = kron_all([self.local_T[k][c] for k, c in enumerate(comps)])
        for e, x in enumerate(self.exception_states):
            T[:, x, :] = self.exception_T[e]
        return T

    def joint_O(self) -> np.ndarray:
        """The flat observation model ``(n_joint_actions, n_states, n_joint_observations)``."""
        if self.O is not None:
            return self.O
        assert self.local_O is not None  # validated: exactly one of O and local_O
        table = component_table(self.n_actions)
        O = np.empty((self.n_joint_actions, self.n_states, self.n_joint_observations))
        for a, comps in enumerate(table):
            O[a] = kron_all([self.local_O[k][c] for k, c in enumerate(comps)])
        return O

    @cached_property
    def _flat(self) -> DecPOMDP:
        return DecPOMDP(
            n_actions=self.n_actions,
            n_observations=self.n_observations,
            T=self.joint_T(),
            O=self.joint_O(),
            R=self.R,
            b0=self.b0,
            discount=self.discount,
            R_next=self.R_next,
            state_names=self.state_names,
            action_names=self.action_names,
            observation_names=self.observation_names,
            name=self.name,
            validate=False,
        )

    def flatten(self) -> DecPOMDP:
        """The joint :class:`DecPOMDP` this factored model implies (computed once, cached)."""
        return self._flat

    @property
    def is_flattened(self) -> bool:
        """Whether :meth:`flatten` has already run (then it allocates nothing more)."""
        return "_flat" in self.__dict__

    def flat_nbytes(self) -> int:
        """Bytes of the new arrays :meth:`flatten` allocates, computed from the sizes alone.

        The joint ``T (A, S, S)`` and, when the observations are local (``local_O``),
        the joint ``O (A, S, Z)``; ``R``, ``b0``, ``R_next`` and a joint ``O`` are
        shared with this model, not copied. Nothing is allocated, so a caller can
        refuse a flattening that would not fit (``twoCorridors_2``: 3.3 GiB).
        """
        A, S, Z = self.n_joint_actions, self.n_states, self.n_joint_observations
        nbytes = A * S * S * 8
        if self.O is None:
            nbytes += A * S * Z * 8
        return nbytes

    def flatten_peak_nbytes(self) -> int:
        """The most memory :meth:`flatten` holds at once, in bytes (an estimate from the sizes).

        Twice :meth:`flat_nbytes`, because :class:`DecPOMDP` copies each writeable array
        it is given when it freezes it while the original is still referenced, plus one
        action's Kronecker product (``(S, S)`` or ``(S, Z)``) being formed.
        """
        S, Z = self.n_states, self.n_joint_observations
        return 2 * self.flat_nbytes() + max(S * S, S * Z) * 8

    def expected_next(self, values: np.ndarray) -> np.ndarray:
        """``E[values(y) | x, a]`` for every ``(a, x)`` without forming the joint ``T``.

        Contracts ``values`` reshaped to ``(X^1, ..., X^n)`` with each agent's
        local transition matrix, then applies the exception rows.
        """
        n = self.n_agents
        W = np.asarray(values, dtype=np.float64).reshape(self.n_local_states)
        # Invariant before agent k: W has axes (A^0..A^{k-1}, X^0..X^{k-1}, Y^k..Y^{n-1}).
        for k, P in enumerate(self.local_T):
            W = np.tensordot(W, P, axes=([2 * k], [2]))  # (..., Y^{k+1}.., A^k, X^k)
            W = np.moveaxis(W, (-2, -1), (k, 2 * k + 1))
        out = W.reshape(self.n_joint_actions, self.n_states).copy()
        assert W.ndim == 2 * n
        for e, x in enumerate(self.exception_states):
            out[:, x] = self.exception_T[e] @ values
        return out

    def realized_reward(self) -> np.ndarray:
        if self.R_next is not None:
            return self.R_next
        return np.broadcast_to(self.R[:, :, None], (*self.R.shape, self.n_states))

    def with_discount(self, discount: float | None) -> TIDecPOMDP:
        return replace_discount(self, discount)

    def content_hash(self) -> str:
        h = hashlib.sha256()
        h.update(repr(("TI", self.n_actions, self.n_observations, self.discount)).encode())
        arrays: list[np.ndarray | None] = [*self.local_T, *(self.local_O or ())]
        arrays += [self.O, self.R, self.b0, self.R_next, self.exception_states, self.exception_T]
        for array in arrays:
            h.update(b"-" if array is None else np.ascontiguousarray(array).tobytes())
        return h.hexdigest()

    # -- validation --------------------------------------------------------
    def _validate(self) -> None:
        n = self.n_agents
        if n == 0:
            raise ModelError("a TI model needs at least one agent")
        if len(self.n_observations) != n:
            raise ModelError(f"{len(self.n_observations)} observation counts for {n} agents")
        A, S, Z = self.n_joint_actions, self.n_states, self.n_joint_observations
        for k, P in enumerate(self.local_T):
            if P.ndim != 3 or P.shape[1] != P.shape[2]:
                raise ModelError(f"local_T[{k}] has shape {P.shape}, expected (A^k, X^k, X^k)")
            labels = (self.action_names[k], self.local_state_names[k])
            check_distributions(f"local_T[{k}]", P, ("a", "x"), labels)
        if (self.O is None) == (self.local_O is None):
            raise ModelError("give exactly one of O (joint) and local_O (one per agent)")
        if self.O is not None:
            check_shape("O", self.O, (A, S, Z))
            check_distributions("O", self.O, ("a", "y"))
        elif self.local_O is not None:
            for k, Ok in enumerate(self.local_O):
                shape = (self.n_actions[k], self.n_local_states[k], self.n_observations[k])
                check_shape(f"local_O[{k}]", Ok, shape)
                check_distributions(f"local_O[{k}]", Ok, ("a", "y"))
        check_shape("R", self.R, (A, S))
        check_finite("R", self.R, ("a", "x"))
        check_shape("b0", self.b0, (S,))
        check_distributions("b0", self.b0[None, :], ("start",))
        if self.R_next is not None:
            check_shape("R_next", self.R_next, (A, S, S))
            check_finite("R_next", self.R_next, ("a", "x", "y"))
        E = len(self.exception_states)
        check_shape("exception_T", self.exception_T, (E, A, S))
        if E:
            if self.exception_states.min() < 0 or self.exception_states.max() >= S:
                raise ModelError(f"exception_states must lie in [0, {S})")
            check_distributions("exception_T", self.exception_T, ("exception", "a"))
        if not 0.0 <= self.discount <= 1.0:
            raise ModelError(f"discount {self.discount} is outside [0, 1]")
