"""The centralized POMDP bound: lower and upper bounds on the team's value with free communication.

If every agent sees every agent's observation, the team acts as one controller
on the joint belief ``b`` over states: the Dec-POMDP becomes the POMDP with
joint actions ``A = ×A^k``, joint observations ``Z = ×Z^k``, ``T (A, S, S)``,
``O (A, S, Z)``, expected reward ``R (A, S)`` and start ``b0`` (the
*communication relaxation*; Pynadath and Tambe, JAIR 2002, the "MTDP with free
communication"). Every decentralized policy is also a policy of this POMDP, so
its finite-horizon optimum bounds every decentralized value from above, and it
is at most the fully observable MMDP's value. Its optimal value with ``k``
steps to go, ``V*_k(b) = max_a [b . R_a + gamma sum_z P(z | b, a) V*_{k-1}(b^{a,z})]``,
``V*_0 = 0``, with the belief update ``b^{a,z}(y) ∝ O[a, y, z] sum_s b(s) T[a, s, y]``,
is bracketed by :func:`pomdp_bound` on the paper's criterion
``E[sum_{t<H} gamma^t r_t]`` (any horizon ``H``, any ``gamma`` in ``[0, 1]``):

- **Lower bound**: point-based backups (Pineau, Gordon and Thrun, IJCAI 2003;
  Spaan and Vlassis, JAIR 2005) of alpha vectors per stage, at belief points
  gathered by forward simulation from ``b0``. A backup at ``b`` builds
  ``alpha = R_a + gamma sum_z M_{a,z} alpha_{i(z)}`` (``M_{a,z}[s, y] = T[a, s, y] O[a, y, z]``)
  from the best ``alpha_{i(z)}`` of the stage below, so every vector is the exact
  value of a conditional plan and ``max_i alpha_i . b0`` is the value of a policy
  (:meth:`PomdpBound.policy`).
- **Upper bound**: the fast informed bound (Hauskrecht, JAIR 2000, section 4.3)
  per stage, tightened by sawtooth interpolation of belief points whose values are
  upper backups (Hauskrecht 2000, section 5.3). Every few batches the FIB vectors
  themselves are re-bounded through the current upper bound of the stage below
  (:meth:`_Solver.tighten_bases`, the corner decomposition of
  :mod:`decpomdp.planning._pomdp_points`).
- **Exploration**: after the simulated points, HSVI trials (Smith and Simmons,
  UAI 2004 and 2005): from ``b0``, act greedily on the upper bound and follow the
  observation with the largest weighted excess gap
  ``P(z | b, a) (U - L)(b^{a,z}) - P(z | b, a) eps gamma^{-(t+1)}`` (sampled in
  proportion to it, so that a batch of trials spreads), then back the points up
  from the end of the horizon to ``b0``.

The run ends when ``upper - lower <= gap * |upper|`` at ``b0``, or when the
:class:`~decpomdp.budget.Budget` runs out; then the bounds reached so far (both
valid at every moment) come back with ``converged=False`` and the budget's name.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._pomdp_points import (
    LowerSets,
    UpperSets,
    belief_key,
    distinct_rows,
)
from decpomdp.planning.evaluate import joint_action_table
from decpomdp.planning.mmdp import solve_mmdp_finite
from decpomdp.simulate import realized_reward_table, sample_start, step

__all__ = ["PomdpBound", "CentralizedPolicy", "pomdp_bound", "RELAXATION"]

RELAXATION = "centralized-pomdp"

#: HSVI explores toward this fraction of the target width (below 1: past the target, so that
#: the last stretch to the target is not explored by ever narrower trajectories).
_EXPLORE = 0.25

#: Bytes of the corners' successors kept in memory, or built at once per chunk.
_CORNER_CHUNK = 64 * 2**20

#: Rounds of one action per belief before the remaining candidates of an upper backup.
_ROUNDS = 2
#: Actions (those of highest upper bound) on which the lower bound is backed up.
_LOWER_ACTIONS = 4

#: How a trajectory chooses its actions: greedy on the upper bound (HSVI), on the
#: lower bound, on the MMDP's Q-values (QMDP), or uniformly at random.
_MODES = ("upper", "lower", "qmdp", "random")


@dataclass(frozen=True)
class _Plans:
    """The lower bound's conditional plans (a frozen copy of :class:`LowerSets`)."""

    alpha: tuple[np.ndarray, ...]  # alpha[k] (N_k, S), k = steps to go
    action: tuple[np.ndarray, ...]  # action[k] (N_k,) joint action
    succ: tuple[np.ndarray, ...]  # succ[k] (N_k, Z) index into stage k - 1


@dataclass(frozen=True)
class PomdpBound:
    """Lower and upper bounds on the centralized POMDP's optimal value from ``b0``.

    Attributes
    ----------
    lower : float
        ``max_i alpha_i . b0``: the exact value of the centralized policy
        :meth:`policy` (so at most the centralized optimum).
    upper : float
        An upper bound on the centralized optimum, hence on every decentralized policy.
    horizon, discount : the criterion ``E[sum_{t<H} gamma^t r_t]``.
    seconds : wall-clock time of the run.
    converged : whether ``upper - lower <= gap * |upper|`` was reached.
    budget : ``None``, or ``"time"`` / ``"memory"`` when that budget ended the run.
    n_points : belief points of the upper bound, over all stages.
    iterations : batches of trajectories explored (the first one simulated).
    relaxation : ``"centralized-pomdp"``.
    gap_target : the requested relative gap.
    n_alpha : alpha vectors (conditional plans) kept, over all stages.
    n_beliefs : distinct beliefs visited, over all stages.
    problem : the model's name.
    stats : counters (``fib_upper``: the fast informed bound alone; ``blind_lower``:
        the best blind policy; ``stalled``: exploration found nothing to improve).
    """

    lower: float
    upper: float
    horizon: int
    discount: float
    seconds: float
    converged: bool
    budget: str | None
    n_points: int
    iterations: int
    relaxation: str = RELAXATION
    gap_target: float = 0.01
    n_alpha: int = 0
    n_beliefs: int = 0
    problem: str = "model"
    stats: dict[str, Any] = field(default_factory=dict)
    _plans: _Plans | None = field(default=None, repr=False, compare=False)
    _model: DecPOMDP | None = field(default=None, repr=False, compare=False)
    _upper: UpperSets | None = field(default=None, repr=False, compare=False)

    @property
    def gap(self) -> float:
        """``(upper - lower) / |upper|`` (``upper - lower`` when ``upper`` is 0)."""
        width = self.upper - self.lower
        return width / abs(self.upper) if self.upper != 0.0 else width

    def to_dict(self) -> dict[str, Any]:
        """The JSON record of ``decpomdp bound``."""
        return {
            "problem": self.problem,
            "relaxation": self.relaxation,
            "lower": self.lower,
            "upper": self.upper,
            "gap": self.gap,
            "gap_target": self.gap_target,
            "horizon": self.horizon,
            "discount": self.discount,
            "seconds": self.seconds,
            "converged": self.converged,
            "budget": self.budget,
            "iterations": self.iterations,
            "n_points": self.n_points,
            "n_alpha": self.n_alpha,
            "n_beliefs": self.n_beliefs,
        }

    def bounds_at(self, belief: np.ndarray, steps: int) -> tuple[float, float]:
        """``(lower, upper)`` bounds on ``V*_steps(belief)``, the optimum with ``steps`` to go.

        ``belief`` : (S,) a distribution over states; ``0 <= steps <= horizon``.
        """
        if self._plans is None or self._upper is None:
            raise ConfigError("this PomdpBound carries no point sets (it was built by hand)")
        if not 0 <= steps <= self.horizon:
            raise ConfigError(f"steps must lie in [0, {self.horizon}], got {steps}")
        b = np.asarray(belief, dtype=np.float64)[None, :]
        lower = float(np.max(b @ self._plans.alpha[steps].T))
        return lower, float(self._upper.value(steps, b)[0])

    def plan_value(self) -> float:
        """The exact expected score of :meth:`policy` (``mode="plan"``) by forward propagation.

        Propagates the joint distribution of the state and the plan being followed,
        ``P(s_t, i_t)``, through ``T``, ``O`` and the plans' successor tables, and sums
        ``gamma^t E[R(a_t, s_t)]``: an evaluation independent of the alpha vectors, equal
        to :attr:`lower` up to rounding.
        """
        if self._plans is None or self._model is None:
            raise ConfigError("this PomdpBound carries no plans (it was built by hand)")
        model, plans, H = self._model, self._plans, self.horizon
        nodes = np.array([int(np.argmax(plans.alpha[H] @ model.b0))])
        mass = model.b0[None, :].copy()  # (nodes, S): P(s_t = s, i_t = node)
        value = 0.0
        for t in range(H):
            k = H - t
            actions = plans.action[k][nodes]
            value += self.discount**t * float(np.einsum("ns,ns->", mass, model.R[actions]))
            if k == 1:
                break
            # P(s', z, node) for every node, then merge the rows that continue with one plan
            predicted = np.empty_like(mass)
            for a in np.unique(actions):
                predicted[actions == a] = mass[actions == a] @ model.T[a]
            nxt = predicted[:, :, None] * model.O[actions]
            succ = plans.succ[k][nodes]  # (nodes, Z)
            nodes, inverse = np.unique(succ.ravel(), return_inverse=True)
            merged = np.zeros((len(nodes), model.n_states))
            np.add.at(merged, inverse.reshape(succ.shape), nxt.transpose(0, 2, 1))
            mass = merged
        return value

    def policy(self, mode: Literal["plan", "belief"] = "plan") -> CentralizedPolicy:
        """The lower bound's centralized policy (a :class:`~decpomdp.policy.Policy`).

        ``mode="plan"`` follows the conditional plan of ``argmax_i alpha_i . b0``:
        its expected score is exactly :attr:`lower`. ``mode="belief"`` tracks the
        joint belief and re-selects the best plan at every step; its value is at
        least :attr:`lower` (by induction on the steps to go).
        """
        if self._plans is None or self._model is None:
            raise ConfigError("this PomdpBound carries no plans (it was built by hand)")
        return CentralizedPolicy(self._model, self._plans, self.horizon, mode)

    def simulate(
        self,
        n_episodes: int = 1000,
        rng: RngLike = 0,
        mode: Literal["plan", "belief"] = "plan",
    ) -> np.ndarray:
        """Discounted scores ``sum_{t<H} gamma^t r_t`` of runs of :meth:`policy`, ``(n_episodes,)``.

        Each run draws ``s_0 ~ b0`` and then, per step, one uniform per agent (the
        policy ignores them) and the two of :func:`decpomdp.simulate.step`: the same
        ``1 + H (n + 2)`` uniforms per run as the evaluation of learned policies.
        The agents receive the realized reward of each outcome.
        """
        if not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
            raise ConfigError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
        policy = self.policy(mode)
        model = self._model
        assert model is not None
        gen = resolve_rng(rng)
        reward = realized_reward_table(model)
        n = model.n_agents
        obs = component_table(model.n_observations)
        table = joint_action_table(model.n_actions)
        scores = np.empty(n_episodes)
        for e in range(n_episodes):
            u = gen.random(1 + self.horizon * (n + 2))
            s = sample_start(model.b0, u[0])
            policy.reset()
            total, disc = 0.0, 1.0
            for t in range(self.horizon):
                row = u[1 + t * (n + 2) : 1 + (t + 1) * (n + 2)]
                individual = policy.act(row[:n])
                a = int(table[tuple(individual)])
                s, z, r = step(model.T, model.O, reward, s, a, row[n], row[n + 1])
                total += disc * r
                disc *= self.discount
                policy.observe(individual, obs[z], r)
            scores[e] = total
        return scores


class CentralizedPolicy:
    """The centralized POMDP policy of a :class:`PomdpBound` (implements ``Policy``).

    It is **not** a decentralized policy: :meth:`observe` uses *all* agents'
    observations (``observations`` is the joint observation, one entry per agent)
    to choose the next joint action, as a team with free communication would.
    Only the communication relaxation may be scored with it; its scores are not
    achievable by agents that see only their own observations.
    """

    def __init__(self, model: DecPOMDP, plans: _Plans, horizon: int, mode: str = "plan"):
        if mode not in ("plan", "belief"):
            raise ConfigError(f"mode must be 'plan' or 'belief', got {mode!r}")
        self._model, self._plans, self._horizon, self.mode = model, plans, horizon, mode
        self._actions = component_table(model.n_actions)
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return self._model.n_agents

    def reset(self) -> None:
        """Back to ``b0`` with ``H`` steps to go."""
        self._k = self._horizon
        self._belief = self._model.b0.copy()
        self._node = int(np.argmax(self._plans.alpha[self._k] @ self._belief))
        self._joint_action: int | None = None

    def act(self, u: np.ndarray) -> np.ndarray:
        """Every agent's component of the plan's joint action, ``(n_agents,)`` (``u`` unused)."""
        if self._k < 1:
            raise ConfigError(f"the policy's horizon of {self._horizon} steps is used up")
        if self.mode == "belief":
            self._node = int(np.argmax(self._plans.alpha[self._k] @ self._belief))
        self._joint_action = int(self._plans.action[self._k][self._node])
        return self._actions[self._joint_action].copy()

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Move on with the *joint* observation (all agents' ``observations``)."""
        model = self._model
        a = joint_index([int(c) for c in actions], model.n_actions)
        z = joint_index([int(c) for c in observations], model.n_observations)
        if self.mode == "plan":
            self._node = int(self._plans.succ[self._k][self._node, z])
        else:
            b = model.O[a, :, z] * (self._belief @ model.T[a])
            mass = b.sum()
            # An impossible observation keeps the prediction (as the belief trackers do).
            self._belief = b / mass if mass > 0.0 else self._belief @ model.T[a]
        self._k -= 1


@dataclass
class _Solver:
    """The state of one run: the model's arrays, both bounds' point sets, the visited beliefs."""

    T: np.ndarray
    Oz: np.ndarray
    R: np.ndarray
    b0: np.ndarray
    gamma: float
    horizon: int
    lower: LowerSets
    upper: UpperSets
    qmdp: np.ndarray  # (H, S, A): MMDP Q-values, qmdp[t] with H - t steps to go
    budget: Budget
    visited: list[np.ndarray] = field(default_factory=list)
    keys: list[dict[bytes, int]] = field(default_factory=list)
    spread: float = 0.5  # share of HSVI trajectories that draw a non-greedy action

    def __post_init__(self) -> None:
        self._corners: tuple[int, np.ndarray, np.ndarray] | None = None
        self._calls = 0

    def tighten_bases(self) -> float:
        """Re-bound every stage's FIB Q-values through the current upper bound (bottom up).

        ``Q'_k(s, a) = R(a, s) + gamma sum_z U_{k-1}(tau_{s,a,z})``, ``tau_{s,a,z}(y) =
        T[a, s, y] O[a, y, z]`` (the successors of the corners, :meth:`_corner_chunks`);
        see :class:`UpperSets`.
        Returns the largest decrease of a Q-value.
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        chunks = self._corner_chunks()
        drop = 0.0
        for k in range(1, self.horizon + 1):
            self.budget.check_time("tightening the fast informed bound")
            values = np.zeros(S * A * Z)
            for lo, rows, live in chunks():
                values[lo + live] = self.upper.value(k - 1, rows)
            Q = self.R.T + self.gamma * values.reshape(S, A, Z).sum(axis=2)
            drop = max(drop, self.upper.tighten_base(k, Q))
        return drop

    def _corner_chunks(self) -> Callable[[], Any]:
        """The corners' successors ``tau_{s,a,z}`` with positive mass, in chunks of states.

        Returns a function yielding ``(offset, rows, live)`` per chunk: ``rows`` the
        successors of the chunk's ``(s, a, z)`` with positive mass and ``live`` their flat
        indices from ``offset``. Kept in memory when the whole set takes at most 64 MiB,
        else rebuilt chunk by chunk on each pass (each chunk reserved in the budget).
        """
        A, S = self.R.shape
        Z = self.Oz.shape[1]
        per_state = array_bytes((A * Z, S))
        step = max(1, _CORNER_CHUNK // per_state)

        def build(lo: int) -> tuple[int, np.ndarray, np.ndarray]:
            hi = min(S, lo + step)
            self.budget.reserve(per_state * (hi - lo) * 2, "the corners' successors")
            # tau[s, a, z, y] = T[a, s, y] O[a, y, z] for the chunk's states s
            tau = self.T[:, lo:hi].transpose(1, 0, 2)[:, :, None, :] * self.Oz[None]
            tau = tau.reshape(-1, S)
            live = np.flatnonzero(tau.sum(axis=1) > 0.0)
            return lo * A * Z, np.ascontiguousarray(tau[live]), live

        if self._corners is None and per_state * S <= _CORNER_CHUNK:
            self._corners = build(0)
        if self._corners is not None:
            cached = self._corners
            return lambda: iter([cached])
        return lambda: (build(lo) for lo in range(0, S, step))

    def branch(self, k: int, beliefs: np.ndarray, actions: np.ndarray, lower: bool = True):
        """Successors of ``(b_j, a_j)`` for each row, with the stage ``k - 1`` bounds there.

        Returns ``tau (m, Z, S)`` (unnormalised: ``tau[j, z].sum() = P(z | b_j, a_j)``),
        ``uv (m, Z)`` the upper bound at each successor and ``QU (m,)``
        ``= b_j . R_{a_j} + gamma sum_z uv``; with ``lower`` also ``lv``, ``li (m, Z)``
        (the best plan of stage ``k - 1`` at each successor) and ``QL (m,)``.
        """
        m, S = beliefs.shape
        A, Z = self.Oz.shape[:2]
        nbytes = array_bytes((m, S)) + array_bytes((m, Z, S)) * 3 + self.upper.nbytes_for(
            m * Z, k - 1
        )
        self._calls += 1
        # reading the resident memory costs a file read: small requests check it now and then
        if nbytes > 2**24 or self._calls % 64 == 0:
            self.budget.reserve(nbytes, "the successor beliefs of a backup")
        predicted = np.empty((m, S))
        for a in np.unique(actions):
            sel = actions == a
            predicted[sel] = beliefs[sel] @ self.T[a]
        tau = predicted[:, None, :] * self.Oz[actions]  # (m, Z, S)
        flat = tau.reshape(-1, S)
        live = flat.sum(axis=1) > 0.0
        rb = np.einsum("ms,ms->m", beliefs, self.R[actions])
        uv = np.zeros(m * Z)
        uv[live] = self.upper.value(k - 1, flat[live])
        uv = uv.reshape(m, Z)
        out = {"tau": tau, "uv": uv, "QU": rb + self.gamma * uv.sum(axis=1)}
        if lower:
            lv = np.zeros(m * Z)
            li = np.zeros(m * Z, dtype=np.int64)
            lv[live], li[live] = self.lower.value(k - 1, flat[live])
            lv, li = lv.reshape(m, Z), li.reshape(m, Z)
            out.update(lv=lv, li=li, QL=rb + self.gamma * lv.sum(axis=1))
        return out

    def backup(self, k: int, beliefs: np.ndarray, lower: bool = True) -> dict[str, np.ndarray]:
        """Both bounds' one-step backups at ``beliefs (K, S)`` with ``k`` steps to go.

        Returns ``QU (K, A)``: upper bounds on ``Q*_k(b, a)``, the smaller of the backup
        ``b . R_a + gamma sum_z U_{k-1}(tau_{b,a,z})`` and ``b . Q_{k, a}`` (the stage's FIB
        vectors, themselves upper bounds on ``Q*_k``). Actions are backed up in two rounds,
        first the best by ``b . Q_{k, a}``, then only those whose ``b . Q_{k, a}`` exceeds the
        best backed-up value (the others cannot be the maximum, and keep ``b . Q_{k, a}``).
        With ``lower``: ``QL (K, A)`` (``-inf`` where not backed up) and ``li (K, A, Z)``,
        for the actions whose upper bound exceeds the lower bound's current value at ``b``
        (no other action can improve it), and ``L (K,)`` that current value.
        """
        K = len(beliefs)
        A, Z = self.Oz.shape[:2]
        base = beliefs @ self.upper.fib[k]  # (K, A)
        QU = base.copy()
        done = np.zeros((K, A), dtype=bool)
        best = np.full(K, -np.inf)
        for round_ in range(_ROUNDS + 1):
            open_ = (base > best[:, None]) & ~done
            if round_ < _ROUNDS:
                # one action per belief: its best by b . Q_{k, a} among those still open
                i = np.flatnonzero(open_.any(axis=1))
                a = np.where(open_[i], base[i], -np.inf).argmax(axis=1)
            else:
                i, a = np.nonzero(open_)
            if len(i) == 0:
                break
            QU[i, a] = np.minimum(self.branch(k, beliefs[i], a, lower=False)["QU"], base[i, a])
            done[i, a] = True
            best = np.where(done, QU, -np.inf).max(axis=1)
        out = {"QU": QU}
        if lower:
            current = self.lower.value(k, beliefs)[0]
            QL = np.full((K, A), -np.inf)
            li = np.zeros((K, A, Z), dtype=np.int64)
            hopeful = QU > current[:, None] + 1e-12 * (1.0 + np.abs(current[:, None]))
            if A > _LOWER_ACTIONS:
                # the lower bound is backed up on the actions of highest upper bound only
                top = np.argsort(-QU, axis=1)[:, :_LOWER_ACTIONS]
                mask = np.zeros_like(hopeful)
                np.put_along_axis(mask, top, True, axis=1)
                hopeful &= mask
            i, a = np.nonzero(hopeful)
            if len(i):
                got = self.branch(k, beliefs[i], a, lower=True)
                QL[i, a], li[i, a] = got["QL"], got["li"]
            out.update(QL=QL, li=li, L=current)
        return out

    def update(self, k: int, beliefs: np.ndarray) -> int:
        """Point-based backups of both bounds at ``beliefs (K, S)`` (stage ``k``); returns changes.

        The lower bound gains the plan ``(a*, i(z))`` at each belief where it beats
        the stage's best vector there; the upper bound gains ``(b, max_a QU)``.
        """
        out = self.backup(k, beliefs, lower=True)
        K = len(beliefs)
        rows = np.arange(K)
        best = out["QL"].argmax(axis=1)
        nxt = out["li"][rows, best]  # (K, Z)
        current = out["L"]
        gain = out["QL"][rows, best] > current + 1e-12 * (1.0 + np.abs(current))
        changes = 0
        if gain.any():
            a, nz = best[gain], nxt[gain]
            cont = self.lower.alpha[k - 1][nz]  # (m, Z, S)
            mixed = (self.Oz[a] * cont).sum(axis=1)  # (m, S): sum_z O[a, y, z] alpha_z(y)
            alphas = np.empty_like(mixed)
            for action in np.unique(a):
                sel = a == action
                alphas[sel] = self.R[action] + self.gamma * (mixed[sel] @ self.T[action].T)
            first = distinct_rows(alphas)
            self.lower.add(k, alphas[first], a[first], nz[first])
            changes += len(first)
        changes += self.upper.add(k, beliefs, out["QU"].max(axis=1))
        return changes

    def remember(self, k: int, beliefs: np.ndarray) -> None:
        """Record the distinct beliefs visited with ``k`` steps to go."""
        keys, new = self.keys[k], []
        for b in beliefs:
            key = belief_key(b)
            if key not in keys:
                keys[key] = len(keys)
                new.append(b)
        if new:
            self.visited[k] = np.concatenate([self.visited[k], np.array(new)])

    def bounds(self) -> tuple[float, float]:
        """``(lower, upper)`` at ``b0``."""
        b0 = self.b0[None, :]
        return float(self.lower.value(self.horizon, b0)[0][0]), float(
            self.upper.value(self.horizon, b0)[0]
        )

    def _upper_actions(
        self,
        k: int,
        t: int,
        beliefs: np.ndarray,
        QU: np.ndarray,
        eps: float,
        gen: np.random.Generator,
    ) -> np.ndarray:
        """HSVI's actions: greedy on ``QU`` for the first trajectory at each belief; the others
        draw among the actions that may still be optimal, in proportion to their excess
        ``QU(b, a) - L(b) - eps gamma^{-t}``, so that a batch refutes several at once.
        """
        actions = QU.argmax(axis=1)
        if self.spread <= 0.0 or len(actions) < 2:
            return actions
        low = self.lower.value(k, beliefs)[0]
        excess = np.maximum(QU - low[:, None] - _excess_threshold(eps, self.gamma, t), 0.0)
        draw = (gen.random(len(actions)) < self.spread) & (excess.sum(axis=1) > 0.0)
        draw[0] = False
        if draw.any():
            cum = np.cumsum(excess[draw], axis=1)
            u = gen.random(int(draw.sum()))[:, None] * cum[:, -1:]
            actions[draw] = np.minimum((u >= cum).sum(axis=1), QU.shape[1] - 1)
        return actions

    def explore(self, modes: np.ndarray, eps: float, gen: np.random.Generator) -> int:
        """One batch of trajectories from ``b0`` (one per entry of ``modes``), then backups.

        Forward: at each stage the trajectories' distinct beliefs get their upper
        Q-values (and lower ones where a trajectory needs them), each picks its action by its mode,
        and its observation by ``P(z | b, a)`` (simulated modes) or by the excess
        gap (``"upper"``, HSVI); an HSVI trajectory ends where no observation has
        a positive excess. Backward: the visited beliefs are backed up from the
        last stage to the first, so improvements reach ``b0``. Returns the number
        of changes to the point sets.
        """
        H = self.horizon
        A = self.R.shape[0]
        beliefs = np.repeat(self.b0[None, :], len(modes), axis=0)
        path: list[np.ndarray] = []
        changes = 0
        for t in range(H):
            k = H - t
            self.budget.check_time("exploring beliefs")
            first = distinct_rows(beliefs)
            uniq = beliefs[first]
            inverse = _inverse(beliefs, uniq)
            self.remember(k, uniq)
            path.append(uniq)
            if k == 1:
                break
            need_lower = bool((modes == 1).any())
            out = self.backup(k, uniq, lower=need_lower)
            out = {key: value[inverse] for key, value in out.items()}
            actions = np.empty(len(modes), dtype=np.int64)
            for m, mode in enumerate(_MODES):
                sel = modes == m
                if not sel.any():
                    continue
                if mode == "upper":
                    actions[sel] = self._upper_actions(k, t, beliefs[sel], out["QU"][sel], eps,
                                                       gen)
                elif mode == "lower":
                    actions[sel] = out["QL"][sel].argmax(axis=1)
                elif mode == "qmdp":
                    actions[sel] = (beliefs[sel] @ self.qmdp[t]).argmax(axis=1)
                else:
                    actions[sel] = gen.integers(0, A, size=int(sel.sum()))
            hsvi = modes == 0
            chosen = self.branch(k, beliefs, actions, lower=bool(hsvi.any()))
            tau = chosen["tau"]  # (K, Z, S)
            prob = tau.sum(axis=2)  # (K, Z)
            weight = prob.copy()
            if hsvi.any():
                threshold = _excess_threshold(eps, self.gamma, t + 1)
                excess = np.maximum(chosen["uv"] - chosen["lv"] - prob * threshold, 0.0)
                weight[hsvi] = excess[hsvi]
            total = weight.sum(axis=1)
            alive = total > 0.0
            if not alive.any():
                break
            u = gen.random(len(modes))
            cum = np.cumsum(weight[alive], axis=1)
            z = np.minimum((u[alive, None] * cum[:, -1:] >= cum).sum(axis=1), weight.shape[1] - 1)
            tau = tau[alive, z]
            beliefs = tau / tau.sum(axis=1, keepdims=True)
            modes = modes[alive]
        for t in range(len(path) - 1, -1, -1):
            self.budget.check_time("backing up beliefs")
            changes += self.update(H - t, path[t])
        return changes


def _inverse(rows: np.ndarray, distinct: np.ndarray) -> np.ndarray:
    """For each row of ``rows``, the index of the equal row of ``distinct`` (to 12 decimals)."""
    lookup = {belief_key(b): i for i, b in enumerate(distinct)}
    return np.array([lookup[belief_key(b)] for b in rows], dtype=np.int64)


def _excess_threshold(eps: float, gamma: float, t: int) -> float:
    """HSVI's target width at depth ``t``: ``eps gamma^{-t}`` (``inf`` past the first step at 0)."""
    if gamma == 0.0:
        return eps if t == 0 else np.inf
    with np.errstate(over="ignore"):
        return float(eps * gamma ** (-t))


def _check(horizon: int, gamma: float, gap: float, batch: int) -> None:
    if not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    if not 0.0 <= gamma <= 1.0:
        raise ConfigError(f"discount must lie in [0, 1], got {gamma}")
    if not (gap >= 0.0 and np.isfinite(gap)):
        raise ConfigError(f"gap must be a finite number >= 0, got {gap}")
    if not isinstance(batch, (int, np.integer)) or batch < 1:
        raise ConfigError(f"batch must be an integer >= 1, got {batch!r}")


@blas_single_threaded
def pomdp_bound(
    model: DecPOMDP | TIDecPOMDP,
    horizon: int,
    discount: float | None = None,
    *,
    gap: float = 0.01,
    time_limit: float | None = None,
    memory_limit: int | None = None,
    budget: Budget | None = None,
    seed: RngLike = 0,
    batch: int = 16,
    simulated: int = 64,
    max_iterations: int | None = None,
    spread: float = 0.5,
    tighten: int = 3,
    interpolation: Literal["fib", "corner"] = "fib",
    engine: Literal["compiled", "reference"] = "compiled",
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> PomdpBound:
    """Bracket the centralized POMDP's optimal ``H``-step value from ``b0`` (module docstring).

    Parameters
    ----------
    model : the Dec-POMDP (flattened: ``T (A, S, S)``, ``O (A, S, Z)``, ``R (A, S)``, ``b0 (S,)``).
    horizon : ``H >= 1`` steps. discount : ``gamma`` in ``[0, 1]`` (default: the model's).
    gap : stop when ``upper - lower <= gap * |upper|`` (0: run until the bounds meet).
    time_limit, memory_limit : seconds and bytes of the :class:`Budget` (ignored when
        ``budget`` is given); when one runs out the current bounds come back with
        ``converged=False`` and ``budget`` naming it.
    seed : seeds the simulated trajectories and the HSVI observation draws.
    batch : HSVI trajectories per iteration. simulated : trajectories of the first,
        simulated, iteration (QMDP-greedy, random, and lower-bound-greedy mixed).
    max_iterations : stop after this many iterations (``None``: no cap).
    spread : share of the HSVI trajectories that, at each step, draw their action among
        those whose upper bound still exceeds the lower one by more than the target,
        instead of the greedy one (0: pure HSVI).
    tighten : every this many iterations, re-bound the FIB Q-values of every stage through
        the upper bound of the stage below (:meth:`_Solver.tighten_bases`; 0: never).
    interpolation : the sawtooth's remainder bound: ``"fib"`` (the fast informed bound,
        tighter) or ``"corner"`` (Hauskrecht's corner values).
    engine : ``"compiled"`` (Numba) or ``"reference"`` (NumPy) sawtooth; equal results.
    progress : called after each iteration with ``{"done", "lower", "upper", "gap"}``.

    Returns
    -------
    PomdpBound, with the lower bound's policy (:meth:`PomdpBound.policy`).
    """
    start = time.perf_counter()
    flat = model.flatten()
    gamma = flat.discount if discount is None else float(discount)
    _check(horizon, gamma, float(gap), batch)
    if not isinstance(tighten, (int, np.integer)) or tighten < 0:
        raise ConfigError(f"tighten must be an integer >= 0, got {tighten!r}")
    if not 0.0 <= spread <= 1.0:
        raise ConfigError(f"spread must lie in [0, 1], got {spread}")
    if interpolation not in ("fib", "corner"):
        raise ConfigError(f"interpolation must be 'fib' or 'corner', got {interpolation!r}")
    if engine not in ("compiled", "reference"):
        raise ConfigError(f"engine must be 'compiled' or 'reference', got {engine!r}")
    if budget is None:
        budget = Budget(time_limit=time_limit, memory_limit=memory_limit)
    gen = resolve_rng(seed)
    A, S, Z = flat.n_joint_actions, flat.n_states, flat.n_joint_observations
    H = int(horizon)
    solver: _Solver | None = None
    ended: str | None = None
    iterations, stalled = 0, False
    fib_upper = blind_lower = float("nan")
    lower_sets: LowerSets | None = None
    mmdp = None
    try:
        budget.reserve(array_bytes((H + 1, S, A)) * 4 + array_bytes((A, S, S)) * 2,
                       "the fast informed bound and the blind plans")
        Oz = np.ascontiguousarray(flat.O.transpose(0, 2, 1))
        lower_sets = LowerSets(flat.T, flat.R, gamma, H, Z)
        mmdp = solve_mmdp_finite(flat, H, gamma)
        solver = _Solver(
            T=flat.T,
            Oz=Oz,
            R=flat.R,
            b0=flat.b0,
            gamma=gamma,
            horizon=H,
            lower=lower_sets,
            upper=UpperSets(flat.T, Oz, flat.R, gamma, H, interpolation, engine, budget),
            qmdp=mmdp.Q,
            budget=budget,
            spread=float(spread),
            visited=[np.zeros((0, S)) for _ in range(H + 1)],
            keys=[{} for _ in range(H + 1)],
        )
        blind_lower, fib_upper = solver.bounds()
        lower, upper = blind_lower, fib_upper
        while not _done(lower, upper, gap):
            if max_iterations is not None and iterations >= max_iterations:
                break
            budget.check_time("exploring beliefs")
            eps = _EXPLORE * gap * abs(upper)
            if iterations == 0:
                modes = gen.choice([1, 2, 3], size=simulated, p=[0.25, 0.5, 0.25])
            else:
                modes = np.zeros(batch, dtype=np.int64)
                modes[: batch // 8] = 1  # a few lower-greedy trajectories keep plans coming
            changes = solver.explore(modes.astype(np.int64), eps, gen)
            iterations += 1
            if tighten and iterations % tighten == 0:
                changes += int(solver.tighten_bases() > 0.0)
            lower, upper = solver.bounds()
            if iterations % 5 == 0 or changes == 0:
                solver.lower.prune(solver.visited)
            if progress is not None:
                progress({"done": iterations, "lower": lower, "upper": upper,
                          "gap": _relative(lower, upper)})
            if changes == 0 and iterations > 1:
                stalled = True
                break
    except BudgetExceeded as error:
        ended = error.budget
    if solver is None:
        if lower_sets is None or mmdp is None or ended is None:
            raise BudgetExceeded("memory", "not even the initial bounds fit in the memory budget")
        # the budget ran out while the FIB was computed: the blind plans and the MMDP bracket it
        plans = _Plans(tuple(lower_sets.alpha), tuple(lower_sets.action), tuple(lower_sets.succ))
        lower = float(np.max(lower_sets.alpha[H] @ flat.b0))
        return PomdpBound(
            lower=lower, upper=mmdp.value, horizon=H, discount=gamma,
            seconds=time.perf_counter() - start, converged=_done(lower, mmdp.value, gap),
            budget=ended, n_points=0, iterations=0, gap_target=float(gap),
            n_alpha=lower_sets.size(), problem=flat.name,
            stats={"fib_upper": float("nan"), "blind_lower": lower, "stalled": False},
            _plans=plans, _model=flat,
        )
    solver.lower.prune(solver.visited)
    lower, upper = solver.bounds()
    plans = _Plans(
        alpha=tuple(a.copy() for a in solver.lower.alpha),
        action=tuple(a.copy() for a in solver.lower.action),
        succ=tuple(a.copy() for a in solver.lower.succ),
    )
    return PomdpBound(
        lower=lower,
        upper=upper,
        horizon=H,
        discount=gamma,
        seconds=time.perf_counter() - start,
        converged=_done(lower, upper, gap),
        budget=ended,
        n_points=solver.upper.size(),
        iterations=iterations,
        gap_target=float(gap),
        n_alpha=solver.lower.size(),
        n_beliefs=sum(len(v) for v in solver.visited),
        problem=flat.name,
        stats={"fib_upper": fib_upper, "blind_lower": blind_lower, "stalled": stalled},
        _plans=plans,
        _model=flat,
        _upper=solver.upper,
    )


def _relative(lower: float, upper: float) -> float:
    return (upper - lower) / abs(upper) if upper != 0.0 else upper - lower


def _done(lower: float, upper: float, gap: float) -> bool:
    """``upper - lower <= gap |upper|``, with a rounding allowance of ``1e-9 (1 + |upper|)``."""
    return upper - lower <= gap * abs(upper) + 1e-9 * (1.0 + abs(upper))

