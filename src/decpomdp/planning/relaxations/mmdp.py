"""The underlying MMDP: the joint state fully observed by one central controller (SPEC 1)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from decpomdp.budget import array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.acting import register_kind

__all__ = [
    "MMDPSolution",
    "solve_mmdp",
    "FiniteHorizonMMDP",
    "solve_mmdp_finite",
    "MMDPPolicy",
    "finite_horizon_mmdp",
]


@dataclass(frozen=True)
class MMDPSolution:
    """Optimal values of the underlying MMDP.

    Attributes
    ----------
    Q : (n_states, n_joint_actions) float64
        ``Q*[s, a] = R[a, s] + gamma * sum_s' T[a, s, s'] V*[s']`` (paper eq. 2).
    V : (n_states,) float64
        ``V*[s] = max_a Q*[s, a]``.
    discount : float
    iterations : int
        Value-iteration sweeps performed.
    residual : float
        Sup-norm of the last Bellman update, below the requested tolerance.
    value : float
        ``b0 @ V*``: the optimal value from the start distribution.
    """

    Q: np.ndarray
    V: np.ndarray
    discount: float
    iterations: int
    residual: float
    value: float


def solve_mmdp(
    model: DecPOMDP | TIDecPOMDP,
    discount: float | None = None,
    tol: float = 1e-10,
    max_iterations: int = 1_000_000,
) -> MMDPSolution:
    """Value iteration on the underlying MMDP (see :func:`_solve_mmdp`); memoised per model.

    Models are immutable, so the solution (read-only arrays) is computed once
    per ``(model, discount, tol)`` and shared.
    """
    gamma = model.discount if discount is None else float(discount)
    return _solve_mmdp(model, gamma, float(tol), int(max_iterations))


@functools.lru_cache(maxsize=64)
def _solve_mmdp(
    model: DecPOMDP | TIDecPOMDP,
    discount: float,
    tol: float,
    max_iterations: int,
) -> MMDPSolution:
    """Value iteration on the underlying MMDP to a sup-norm residual below ``tol``.

    ``V_{k+1}[s] = max_a (R[a, s] + gamma * sum_s' T[a, s, s'] V_k[s'])``. For a
    transition-independent model the expectation is taken factor by factor
    (:meth:`TIDecPOMDP.expected_next`), so the joint ``T`` is never formed.

    Parameters
    ----------
    model : the Dec-POMDP (flat or TI).
    discount : ``gamma`` (default: the model's); must be below 1.
    tol : stop when the sup-norm error bound ``residual * gamma / (1 - gamma)``
        is below ``tol`` (so ``|V - V*| < tol`` everywhere, and the residual too).
    """
    gamma = discount
    if not 0.0 <= gamma < 1.0:
        raise ConfigError(
            f"the MMDP value needs a discount in [0, 1), got {gamma} "
            "(pass discount=0.95, or --discount on the command line)"
        )
    R = model.R
    V = np.zeros(model.n_states)
    residual = np.inf
    for iteration in range(1, max_iterations + 1):  # noqa: B007 (used after the loop)
        Q = R + gamma * model.expected_next(V)  # (A, S)
        V_new = Q.max(axis=0)
        residual = float(np.max(np.abs(V_new - V)))
        V = V_new
        if residual * gamma / (1.0 - gamma) < tol or residual == 0.0:
            break
    else:
        raise ConfigError(f"value iteration did not reach {tol:g} in max_iterations = "
                          f"{max_iterations} sweeps; raise max_iterations or tol")
    Q = (R + gamma * model.expected_next(V)).T.copy()
    V = Q.max(axis=1)
    Q.flags.writeable = False
    V.flags.writeable = False
    return MMDPSolution(
        Q=Q,
        V=V,
        discount=gamma,
        iterations=iteration,
        residual=residual,
        value=float(model.b0 @ V),
    )


@dataclass(frozen=True)
class FiniteHorizonMMDP:
    """Optimal finite-horizon values of the underlying MMDP.

    Attributes
    ----------
    Q : (horizon, n_states, n_joint_actions) float64
        ``Q[t, s, a]``: the optimal value of taking ``a`` in ``s`` with
        ``horizon - t`` steps to go (step ``t``'s reward undiscounted).
    policy : (horizon, n_states) int64
        ``argmax_a Q[t, s, a]``.
    value : float
        ``b0 @ max_a Q[0, :, a]``: the optimal ``sum_{t<horizon} gamma^t r_t`` from ``b0``.
    """

    Q: np.ndarray
    policy: np.ndarray
    discount: float
    value: float


def solve_mmdp_finite(
    model: DecPOMDP | TIDecPOMDP, horizon: int, discount: float | None = None
) -> FiniteHorizonMMDP:
    """Backward induction on the MMDP for ``horizon`` steps (the 50-step bound of SPEC 3/6).

    ``V_H = 0``; ``Q_t[s, a] = R[a, s] + gamma * sum_s' T[a, s, s'] V_{t+1}[s']``.
    Any decentralized policy scores at most ``value`` on the same measure.
    """
    gamma = model.discount if discount is None else float(discount)
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise ConfigError(f"horizon must be an integer >= 1, got {horizon!r}")
    V = np.zeros(model.n_states)
    Q = np.empty((horizon, model.n_states, model.n_joint_actions))
    for t in range(horizon - 1, -1, -1):
        Q[t] = (model.R + gamma * model.expected_next(V)).T
        V = Q[t].max(axis=1)
    return FiniteHorizonMMDP(
        Q=Q, policy=Q.argmax(axis=2), discount=gamma, value=float(model.b0 @ V)
    )


class MMDPPolicy:
    """The finite-horizon MMDP's optimal policy ``policy[t, s]``, as a centralized Policy.

    It is **not** a decentralized policy: it sees the *state*. The simulator tells it
    the current state before every :meth:`act` (:meth:`see_state`, the extension of
    :class:`decpomdp.policy.Policy` for fully observable policies, announced by
    ``sees_state = True``); its scores bound what any team of agents that see only
    their own observations can reach, and are not achievable by one.
    """

    sees_state = True

    def __init__(self, table: np.ndarray, n_actions: tuple[int, ...]):
        from decpomdp.models.joint import component_table

        self.table = np.asarray(table, dtype=np.int64)
        self.n_actions = tuple(int(a) for a in n_actions)
        self._components = component_table(self.n_actions)
        if self.table.ndim != 2 or (
            self.table.size and not 0 <= self.table.min() <= self.table.max()
            < len(self._components)
        ):
            raise ConfigError(
                f"an MMDP policy table is (H, S) joint actions in [0, {len(self._components)}),"
                f" got shape {self.table.shape}"
            )
        self.reset()

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        return int(self._components.shape[1])

    @property
    def horizon(self) -> int:
        """``H``: the steps the table covers."""
        return int(self.table.shape[0])

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Back to step 0 (``rng`` unused: the policy is deterministic)."""
        self._t, self._s = 0, -1

    def see_state(self, state: int) -> None:
        """The current state (called by the simulator before every :meth:`act`)."""
        self._s = int(state)

    def act(self, u: np.ndarray | None = None) -> np.ndarray:
        """Every agent's component of the joint action ``policy[t, s]``."""
        if self._s < 0:
            raise ConfigError("the MMDP policy sees the state: run it with decpomdp.evaluation."
                              "evaluate (the simulator calls see_state before every act)")
        if self._t >= self.horizon:
            raise ConfigError(f"the MMDP policy covers {self.horizon} steps; it cannot act at "
                              f"step {self._t}")
        return self._components[self.table[self._t, self._s]].copy()

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Move on one step (the next state comes through :meth:`see_state`)."""
        self._t += 1


@planner("mmdp", "stages", single_threaded=False)
def finite_horizon_mmdp(run: Run) -> Outcome:
    """The finite-horizon MMDP in the planner vocabulary (SPEC 10): an upper bound on every
    decentralized policy's ``sum_{t<H} gamma^t E[r_t]``.

    Backward induction (:func:`solve_mmdp_finite`). ``value == upper`` is the MMDP's
    optimum, ``optimal`` True for the relaxation, and ``policy`` the centralized
    :class:`MMDPPolicy` that attains it (it sees the state). The work unit is one stage
    of backward induction, all ``H`` spent at once (the values need every one); ``seed``
    is recorded and unused (the method is deterministic).
    """
    flat, H = run.model, run.horizon
    assert H is not None
    shape = (H, flat.n_states, flat.n_joint_actions)
    if run.progress is not None:
        run.progress({"building": "Q-values", "shape": shape, "bytes": array_bytes(shape)})
    run.budget.reserve(2 * array_bytes(shape), "the MMDP's Q-values and policy")
    run.budget.spend(H, "backward induction")  # all stages or none: the values need every one
    solution = solve_mmdp_finite(flat, H, run.discount)
    return Outcome(
        MMDPPolicy(solution.policy, flat.n_actions),
        solution.value,
        solution.value,
        optimal=True,
        settings={"relaxation": "mmdp"},
    )


register_kind(
    "mmdp",
    MMDPPolicy,
    lambda p: {"table": p.table.tolist(), "n_actions": list(p.n_actions)},
    lambda rec, model: MMDPPolicy(np.asarray(rec["table"], np.int64), rec["n_actions"]),
)
