"""Stochastic finite-state controllers for infinite-horizon discounted Dec-POMDPs.

Each agent ``k`` runs an ``N``-node controller: in node ``q`` it draws its action
from ``psi^k[q, a]``, and on observing ``z`` moves to node ``q'`` with probability
``eta^k[q, z, q']``; it starts in node ``q`` with probability ``iota^k[q]``
(Bernstein, Hansen and Zilberstein, IJCAI 2005; Amato, Bernstein and Zilberstein,
JAAMAS 2010). For two agents the controllers' value solves the linear system
over joint nodes and states (the Bellman equation of the Markov chain they induce)

    V(q, s) = sum_a Psi(q, a) [R(a, s) + gamma sum_{s', z} T(a, s, s') O(a, s', z)
              sum_{q'} H(q, z, q') V(q', s')],

``Psi(q, a) = prod_k psi^k(q_k, a_k)``, ``H(q, z, q') = prod_k eta^k(q_k, z_k, q'_k)``,
and the value from the start is ``J = sum_{q, s} iota(q) b0(s) V(q, s)``.

The controllers are optimised by gradient ascent (Adam) on softmax logits of
``psi``, ``eta`` and ``iota``, using the exact gradient of ``J``: with the
discounted occupancy ``d = (I - gamma M)^{-T} (iota b0)``,
``dJ/dPsi(q, a) = sum_s d(q, s) Q(q, s, a)`` and
``dJ/dH(q, z, q') = gamma sum_{s'} F(q, z, s') V(q', s')`` (the policy-gradient
theorem for the joint controller; cf. Meuleau, Peshkin, Kim and Kaelbling,
UAI 1999), from several random starts. The ``H-step score`` is computed exactly
by propagating the joint distribution over nodes and states.

Two entry points: :func:`optimize_controllers` (the infinite-horizon optimiser, which
returns the controllers' arrays as a :class:`ControllerResult`) and :func:`controllers`,
the same search in the planner vocabulary (SPEC 10), which returns a
:class:`~decpomdp.planning.result.PlanResult` whose policy is a
:class:`~decpomdp.planning.policies.acting.ControllerPolicy`.

**Work.** Both count their work in *evaluations* (:data:`WORK_UNIT`): one exact
evaluation of a joint controller, i.e. one linear solve of the system above, for a
candidate of the local search or (with the gradient, two solves of one matrix) for
one gradient step of one restart. The count depends only on the model, the settings
and the seed, so a ``work_limit`` stops the search at the same evaluation on every
machine; ``time_limit`` and ``memory_limit`` are safety stops.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp._rng import RngLike
from decpomdp.budget import Budget, BudgetExceeded, array_bytes, resolve_budget
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.acting import ControllerPolicy
from decpomdp.planning.result import check_problem, resolve_seed

__all__ = [
    "WORK_UNIT",
    "ControllerResult",
    "controllers",
    "optimize_controllers",
    "controller_system",
]

#: What the controllers' work budget counts (module docstring).
WORK_UNIT = "evaluations"

#: The largest discount the half-open ``[0, 1)`` admits (for :func:`check_problem`).
_BELOW_ONE = math.nextafter(1.0, 0.0)


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _check_two_agents(model: DecPOMDP) -> None:
    if model.n_agents != 2:
        raise ConfigError(
            f"finite-state controllers are implemented for two agents; {model.name!r} has "
            f"{model.n_agents}"
        )


def _problem(model: Any, horizon: Any, discount: Any) -> tuple[DecPOMDP, int | None, float]:
    """The flat two-agent model, ``H`` (``None``: infinite) and ``gamma < 1``, or ConfigError.

    The discount is checked here first, with the hint the CLI has always given, since the
    bundled files of undiscounted problems (Dec-Tiger) have discount 1.
    """
    if hasattr(model, "discount"):
        gamma = model.discount if discount is None else discount
        try:
            ok = 0.0 <= float(gamma) < 1.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(
                f"controllers need a discount in [0, 1), got {gamma} (pass --discount 0.95)"
            )
    flat, H, gamma = check_problem(
        model, horizon, discount, max_discount=_BELOW_ONE, allow_infinite=True
    )
    _check_two_agents(flat)
    return flat, H, gamma


def _count(name: str, value: Any, low: int) -> int:
    """``value`` as an int ``>= low``, or a ConfigError naming the setting."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class _Settings:
    """The search's options, checked (:func:`_settings`)."""

    n_nodes: int
    restarts: int
    iterations: int
    learning_rate: float
    local_search: int


def _settings(
    model: DecPOMDP, n_nodes: Any, restarts: Any, iterations: Any, learning_rate: Any,
    local_search: Any,
) -> _Settings:
    """Checked options; ``local_search=None`` becomes its default for the system's order."""
    N = _count("n_nodes", n_nodes, 1)
    try:
        rate_ok = math.isfinite(float(learning_rate)) and float(learning_rate) > 0
    except (TypeError, ValueError):
        rate_ok = False
    if not rate_ok:
        raise ConfigError(f"learning_rate must be a positive number, got {learning_rate!r}")
    if local_search is None:
        size = N * N * model.n_states  # the linear system's order; a solve costs ~ size^3
        local_search = (
            2000 if size <= 128 else 1000 if size <= 400 else 300 if size <= 800 else 100
        )
    return _Settings(
        n_nodes=N,
        restarts=_count("restarts", restarts, 1),
        iterations=_count("iterations", iterations, 0),
        learning_rate=learning_rate,
        local_search=_count("local_search", local_search, 0),
    )


def controller_system(
    model: DecPOMDP,
    psi: tuple[np.ndarray, ...],
    eta: tuple[np.ndarray, ...],
    discount: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Markov chain of two controllers over ``(joint node, state)``.

    Parameters
    ----------
    psi : per agent ``(N, |A^k|)`` action distributions.
    eta : per agent ``(N, |Z^k|, N)`` node transitions.

    Returns
    -------
    (r, M, Psi, H) : ``r (Q, S)`` expected reward, ``M (Q*S, Q*S)`` transition matrix of
        the chain (row ``q*S + s``), ``Psi (Q, A)`` and ``H (Q, Z, Q)``; joint nodes
        ``Q = N^2`` are indexed like joint actions (agent 1 slowest).
    """
    N1, N2 = psi[0].shape[0], psi[1].shape[0]
    S = model.n_states
    Psi = np.einsum("ia,jb->ijab", psi[0], psi[1]).reshape(N1 * N2, -1)
    H = np.einsum("iyk,jwl->ijywkl", eta[0], eta[1]).reshape(
        N1 * N2, model.n_joint_observations, N1 * N2
    )
    r = Psi @ model.R  # (Q, S)
    TO = _to(model)
    K = (Psi @ TO.reshape(model.n_joint_actions, -1)).reshape(-1, S, model.n_joint_observations, S)
    # M[q, s, q', s'] = sum_z K[q, s, z, s'] H[q, z, q']
    M = np.matmul(K.transpose(0, 1, 3, 2), H[:, None]).transpose(0, 1, 3, 2)
    Q = N1 * N2
    return r, M.reshape(Q * S, Q * S) * 1.0, Psi, H


_TO_CACHE: dict[int, tuple[DecPOMDP, np.ndarray]] = {}


def _to(model: DecPOMDP) -> np.ndarray:
    """``TO[a, s, z, s'] = T[a, s, s'] O[a, s', z]`` (cached per model)."""
    hit = _TO_CACHE.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    TO = np.einsum("ast,atz->aszt", model.T, model.O)
    _TO_CACHE.clear()
    _TO_CACHE[id(model)] = (model, TO)
    return TO


@dataclass(frozen=True, eq=False)
class ControllerResult:
    """The best stochastic controllers found, their value and their finite-horizon score.

    Attributes
    ----------
    value : float
        Infinite-horizon discounted value from ``b0`` (exact linear solve).
    n_nodes : int
        Nodes per agent ``N``.
    psi : tuple of (N, |A^k|) float64
        Action distribution of each node.
    eta : tuple of (N, |Z^k|, N) float64
        Node transition distribution for each node and observation.
    iota : tuple of (N,) float64
        Start node distribution.
    discount : float
    restarts : int
        Random starts run (one that a budget interrupted included).
    restart_values : list of float
        Final value of each start (for an interrupted one: its best so far).
    seconds : float
    budget : str or None
        ``"work"``, ``"time"`` or ``"memory"`` when that budget stopped the search early
        (the controllers are then the best found before it), ``None`` otherwise.
    work : int
        Evaluations spent (:data:`WORK_UNIT`).
    work_unit : str
    """

    value: float
    n_nodes: int
    psi: tuple[np.ndarray, ...]
    eta: tuple[np.ndarray, ...]
    iota: tuple[np.ndarray, ...]
    discount: float
    restarts: int
    restart_values: list[float]
    seconds: float
    _model: DecPOMDP = field(repr=False)
    budget: str | None = None
    work: int = 0
    work_unit: str = WORK_UNIT

    @blas_single_threaded
    def score(self, horizon: int = 50) -> float:
        """Exact ``E[sum_{t<horizon} gamma^t r_t]`` from ``b0`` under the controllers."""
        r, M, _, _ = controller_system(self._model, self.psi, self.eta, self.discount)
        start = np.outer(np.outer(self.iota[0], self.iota[1]).ravel(), self._model.b0).ravel()
        x, total = start, 0.0
        rr = r.ravel()
        for t in range(int(horizon)):
            total += self.discount**t * float(x @ rr)
            x = x @ M
        return float(total)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays (``psi[k][q][a]``, ``eta[k][q][z][q']``, ``iota[k][q]``)."""
        return {
            "n_nodes": self.n_nodes,
            "psi": [p.tolist() for p in self.psi],
            "eta": [e.tolist() for e in self.eta],
            "iota": [i.tolist() for i in self.iota],
        }


def _evaluate(model, psi, eta, iota, gamma, grad: bool):
    S = model.n_states
    r, M, Psi, H = controller_system(model, psi, eta, gamma)
    Qn = Psi.shape[0]
    iot = np.outer(iota[0], iota[1]).ravel()
    start = np.outer(iot, model.b0).ravel()
    system = np.eye(Qn * S) - gamma * M
    V = np.linalg.solve(system, r.ravel())
    J = float(start @ V)
    if not grad:
        return J, None
    d = np.linalg.solve(system.T, start).reshape(Qn, S)
    V2 = V.reshape(Qn, S)
    TO = _to(model)
    A, Z = model.n_joint_actions, model.n_joint_observations
    W = np.einsum("qzp,pt->qzt", H, V2)  # (Q, Z, S')
    G = (TO.reshape(A * S, Z * S) @ W.reshape(Qn, Z * S).T).reshape(A, S, Qn)
    gPsi = d @ model.R.T + gamma * np.einsum("qs,asq->qa", d, G)
    DP = (d[:, None, :] * Psi[:, :, None]).reshape(Qn, A * S)
    F = (DP @ TO.reshape(A * S, Z * S)).reshape(Qn, Z, S)
    gH = gamma * np.einsum("qzt,pt->qzp", F, V2)
    gI = (V2 @ model.b0).reshape(len(iota[0]), len(iota[1]))
    N1, N2 = psi[0].shape[0], psi[1].shape[0]
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    gPsi4 = gPsi.reshape(N1, N2, A1, A2)
    gH6 = gH.reshape(N1, N2, Z1, Z2, N1, N2)
    grads = (
        (np.einsum("ijab,jb->ia", gPsi4, psi[1]), np.einsum("ijab,ia->jb", gPsi4, psi[0])),
        (np.einsum("ijywkl,jwl->iyk", gH6, eta[1]), np.einsum("ijywkl,iyk->jwl", gH6, eta[0])),
        (gI @ iota[1], iota[0] @ gI),
    )
    return J, grads


def _softmax_grad(p: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Gradient with respect to the logits of ``p = softmax(logits)`` (last axis)."""
    return p * (g - (p * g).sum(axis=-1, keepdims=True))


def _one_hot(index: np.ndarray, size: int) -> np.ndarray:
    return np.eye(size)[index]


def _deterministic(act, nxt, N):
    """``(psi, eta, iota)`` of deterministic controllers that start in node 0."""
    psi = tuple(_one_hot(a, p) for a, p in act)
    eta = tuple(_one_hot(x, N) for x in nxt)
    iota = tuple(_one_hot(np.array(0), N) for _ in range(2))
    return psi, eta, iota


_DOING = "optimising controllers"


def _spend(meter: Meter) -> None:
    """Spend the unit of work of the evaluation about to be made (:data:`WORK_UNIT`).

    Work is checked before each evaluation, so that a work limit stops at the same one on
    every machine; time and memory after it (``meter.tick``), once the evaluation is
    recorded, so that a safety stop never leaves the search without controllers.
    """
    meter.budget.spend(1, _DOING)


def _deterministic_value(model, act, nxt, N, gamma, meter, state):
    """The value of deterministic controllers: one unit of work, spent before the solve.

    The best value so far of the restart is kept in ``state["run"]`` (as arrays) before
    the time and memory are checked, so that a budget that stops the local search leaves
    its best controllers behind.
    """
    probs = _deterministic(zip(act, model.n_actions), nxt, N)
    _spend(meter)
    value = _evaluate(model, *probs, gamma, False)[0]
    if value > state["run"][0]:
        state["run"] = (value, [*probs[0], *probs[1], *probs[2]])
    meter.tick(_DOING)
    return value


def _local_search(model, act, nxt, N, gamma, gen, evals, meter, state):
    """Iterated local search over deterministic controllers, within ``evals`` evaluations.

    Hill climbing by first improvement, then, from the best controllers so far,
    random kicks (three random changes) followed by hill climbing again, keeping
    whatever is best (Lourenco, Martin and Stuetzle, "Iterated local search", 2003).
    ``evals`` counts the climbs' trial evaluations (not each climb's first one); the
    work budget counts every evaluation.
    """
    count = {"evals": 0}
    best = _hill_climb(model, act, nxt, N, gamma, gen, evals, meter, state, count)
    sizes = [model.n_actions[k] for k in range(2)]
    moved = count["evals"] > 0
    # a climb without a trial evaluation had no move to try (one node, one action each):
    # kicks cannot change anything either, so stop instead of looping for ever
    while count["evals"] < evals and moved:
        before = count["evals"]
        act = [a.copy() for a in best[0]]
        nxt = [x.copy() for x in best[1]]
        both = all(np.array_equal(a, b) for a, b in ((act[0], act[1]), (nxt[0], nxt[1])))
        for _ in range(3):
            k = int(gen.integers(2))
            q = int(gen.integers(N))
            agents = (0, 1) if both else (k,)
            if gen.random() < 0.5:
                c = int(gen.integers(sizes[k]))
                for j in agents:
                    act[j][q] = c
            else:
                z, c = int(gen.integers(nxt[k].shape[1])), int(gen.integers(N))
                for j in agents:
                    nxt[j][q, z] = c
        trial = _hill_climb(model, act, nxt, N, gamma, gen, evals, meter, state, count)
        if trial[2] > best[2]:
            best = trial
        moved = count["evals"] > before
    return best


def _moves(sizes, act, nxt, N):
    """Every single change of one agent's action or successor (and, where the agents have
    the same sizes, of both agents' at once): ``(agent or "both", kind, q, z, choice)``."""
    moves = []
    paired = sizes[0] == sizes[1] and nxt[0].shape == nxt[1].shape
    for k in (0, 1, "both") if paired else (0, 1):
        agent = 0 if k == "both" else k
        for q in range(N):
            moves += [(k, "act", q, None, c) for c in range(sizes[agent]) if c != act[agent][q]]
            for z in range(nxt[agent].shape[1]):
                moves += [(k, "nxt", q, z, c) for c in range(N) if c != nxt[agent][q, z]]
    return moves


def _hill_climb(model, act, nxt, N, gamma, gen, evals, meter, state, count):
    """First-improvement hill climbing over deterministic controllers.

    A move changes one node's action or one (node, observation) successor of one
    agent; where the agents have the same sizes, the same change made for both
    is tried as well (it escapes miscoordinated optima such as both agents
    opening a door forever, and symmetric problems such as Dec-Tiger have their
    good controllers among identical ones). Returns the local optimum and its value.
    """
    sizes = [model.n_actions[k] for k in range(2)]
    act = [a.copy() for a in act]
    nxt = [x.copy() for x in nxt]
    value = _deterministic_value(model, act, nxt, N, gamma, meter, state)
    sideways = 4 * N
    improved = True
    while improved and count["evals"] < evals:
        improved = False
        moves = _moves(sizes, act, nxt, N)
        for i in gen.permutation(len(moves)):
            if count["evals"] >= evals:
                break
            k, kind, q, z, c = moves[i]
            trial_act = [a.copy() for a in act]
            trial_nxt = [x.copy() for x in nxt]
            for j in (0, 1) if k == "both" else (k,):
                if kind == "act":
                    trial_act[j][q] = c
                else:
                    trial_nxt[j][q, z] = c
            v = _deterministic_value(model, trial_act, trial_nxt, N, gamma, meter, state)
            count["evals"] += 1
            if v > value + 1e-10 * max(1.0, abs(value)):
                act, nxt, value, improved = trial_act, trial_nxt, v, True
                break
            if sideways > 0 and v >= value - 1e-10 * max(1.0, abs(value)):
                # a plateau (e.g. the grid's robots never reaching their goals, where
                # no single change matters): take a few equal-valued steps across it
                sideways -= 1
                act, nxt, improved = trial_act, trial_nxt, True
                break
    return act, nxt, value


@blas_single_threaded
def optimize_controllers(
    model: DecPOMDP,
    n_nodes: int,
    *,
    discount: float | None = None,
    restarts: int = 8,
    iterations: int = 150,
    seed: RngLike = 0,
    time_limit: float | None = None,
    learning_rate: float = 0.2,
    local_search: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    memory_limit: int | str | None = None,
    budget: Budget | None = None,
    work_limit: int | None = None,
) -> ControllerResult:
    """Best ``n_nodes``-node stochastic controllers per agent, from random restarts.

    Restarts ``0 (mod 3)`` (i) draw random deterministic controllers (the same
    for both agents where their sizes allow), (ii) improve them by iterated local
    search over deterministic controllers (:func:`_local_search`), and (iii)
    polish the result, softened to logits ``1.5 * one_hot``, by Adam ascent on
    the exact gradient of the value (module docstring). The other restarts run
    the gradient ascent alone, from logits drawn from ``N(0, 0.1^2)`` (``1 mod 3``)
    or ``N(0, 1)`` (``2 mod 3``). Where an evaluation is cheap (``N^2 |S| <= 128``,
    Dec-Tiger up to 8 nodes) every restart is of the first kind, alternately with
    identical and independent initial controllers. Local search is what escapes Dec-Tiger's
    always-listen optimum; gradient steps from stochastic controllers are what
    cross the grid's plateaus (deterministic robots that never meet their goals).
    The best controllers over all restarts are kept.

    Parameters
    ----------
    model : flat (or TI, flattened here) two-agent Dec-POMDP.
    n_nodes : nodes per agent ``N >= 1``.
    discount : ``gamma`` in ``[0, 1)`` (default: the model's).
    restarts : random starts (>= 1), seeded by ``seed``.
    iterations : Adam steps per start (>= 0; 0: deterministic controllers only).
    seed : an int >= 0, a SeedSequence or a Generator.
    time_limit : seconds, a safety stop: the search ends after the first evaluation past it.
    memory_limit : bytes of resident memory (or a size such as ``"4G"``; default: half of
        the machine's), checked before the linear systems are first built and every 16
        evaluations.
    work_limit : evaluations (:data:`WORK_UNIT`, >= 1; default: none). Without one the
        search is still finite and deterministic: at most ``restarts * (2 * local_search
        + iterations + 2)`` evaluations.
    budget : a ready :class:`~decpomdp.budget.Budget` (instead of the three limits).
        When a budget ends the search, the best controllers so far are returned and
        ``budget`` names it (``BudgetExceeded`` only if not one was evaluated).
    learning_rate : Adam step size on the logits (> 0).
    local_search : trial evaluations allowed to the iterated local search of each restart
        (default: 2000, 1000, 300 or 100 for systems of order ``N^2 |S|`` up to 128, 400,
        800, or more).
    progress : called with ``{"building", "bytes"}`` before the linear system is first
        built, then after each start with ``{"done", "restarts", "best", "work"}``.

    Raises
    ------
    ConfigError
        Not two agents, a discount outside ``[0, 1)``, or a bad setting.
    """
    model, _, gamma = _problem(model, None, discount)
    settings = _settings(model, n_nodes, restarts, iterations, learning_rate, local_search)
    gen, _ = resolve_seed(seed)
    budget = resolve_budget(budget, time_limit, memory_limit, work_limit)
    return _search(model, gamma, settings, gen, budget, progress)


def _to_shape(model: DecPOMDP) -> tuple[int, ...]:
    """Shape of ``TO[a, s, z, s']`` (:func:`_to`)."""
    S = model.n_states
    return (model.n_joint_actions, S, model.n_joint_observations, S)


def _search(model, gamma, settings, gen, budget, progress) -> ControllerResult:
    """:func:`optimize_controllers` after its arguments are checked."""
    start_time = time.perf_counter()
    work_before = budget.work
    N = settings.n_nodes
    order = N * N * model.n_states
    # the chain's matrix, I - gamma M, the solves' LU copies and the gradient's products
    nbytes = 6 * array_bytes((order, order)) + 4 * array_bytes(_to_shape(model))
    what = f"the {N}-node controllers' linear system (order {order})"
    if progress is not None:
        progress({"building": what, "bytes": nbytes})
    budget.reserve(nbytes, what)
    meter = Meter(budget, every=16)  # one tick after each evaluation (work: _spend)
    ended: str | None = None
    state: dict[str, Any] = {"best": (-np.inf, None), "run": (-np.inf, None), "values": []}
    try:
        with guarded(_DOING):
            _restarts(model, gamma, settings, gen, meter, progress, state)
    except BudgetExceeded as error:
        ended = error.budget
        run = state["run"]
        if run[1] is not None:  # the interrupted restart: its best so far counts
            state["values"].append(float(run[0]))
            if run[0] > state["best"][0]:
                state["best"] = run
        if state["best"][1] is None:  # (only a memory stop before the first evaluation)
            raise
    probs = state["best"][1]
    psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
    value, _ = _evaluate(model, psi, eta, iota, gamma, grad=False)  # outside the budget
    return ControllerResult(
        value=float(value),
        n_nodes=N,
        psi=psi,
        eta=eta,
        iota=iota,
        discount=gamma,
        restarts=len(state["values"]),
        restart_values=state["values"],
        seconds=time.perf_counter() - start_time,
        _model=model,
        budget=ended,
        work=int(budget.work - work_before),
    )


def _restarts(model, gamma, settings, gen, meter, progress, state):
    """The restarts of :func:`optimize_controllers`, keeping ``state["best"]`` (value, probs),
    the current restart's best ``state["run"]`` and ``state["values"]`` up to date, so that a
    budget that ends a restart leaves the best so far behind."""
    values = state["values"]
    for restart in range(settings.restarts):
        probs0, logits = _start(model, gamma, settings, gen, restart, meter, state)
        _spend(meter)
        J0 = _evaluate(model, (probs0[0], probs0[1]), (probs0[2], probs0[3]),
                       (probs0[4], probs0[5]), gamma, False)[0]
        state["run"] = (J0, probs0)
        meter.tick(_DOING)
        run_best = _ascend(model, gamma, settings, logits, meter, state)
        values.append(float(run_best[0]))
        if run_best[0] > state["best"][0]:
            state["best"] = run_best
        state["run"] = (-np.inf, None)
        if progress is not None:
            progress({"done": restart + 1, "restarts": settings.restarts,
                      "best": state["best"][0], "work": meter.budget.work})


def _start(model, gamma, settings, gen, restart, meter, state):
    """The start of restart ``restart``: its controllers' arrays and the logits the
    gradient ascent begins from (:func:`optimize_controllers` says which kind)."""
    N = settings.n_nodes
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    symmetric = (A1, Z1) == (A2, Z2)
    shapes = [(N, A1), (N, A2), (N, Z1, N), (N, Z2, N), (N,), (N,)]
    cheap = N * N * model.n_states <= 128
    if not cheap and restart % 3 != 0:
        # a stochastic start, gradient ascent only: logits from N(0, 1), or from
        # N(0, 0.1^2) (nearly uniform controllers, which explore the whole space)
        logits = [gen.normal(size=sh) * (1.0 if restart % 3 == 2 else 0.1) for sh in shapes]
        return [_softmax(x) for x in logits], logits
    # (i) random deterministic controllers, the same for both agents where sizes allow
    act = [gen.integers(0, A1, N), gen.integers(0, A2, N)]
    nxt = [gen.integers(0, N, (N, Z1)), gen.integers(0, N, (N, Z2))]
    if symmetric and (not cheap or restart % 2 == 0):
        act[1], nxt[1] = act[0].copy(), nxt[0].copy()
    # (ii) iterated local search over deterministic controllers
    act, nxt, _ = _local_search(model, act, nxt, N, gamma, gen, settings.local_search, meter,
                                state)
    # (iii) exact-gradient ascent from the result, softened to logits 1.5 * one_hot
    psi0, eta0, iota0 = _deterministic(zip(act, (A1, A2)), nxt, N)
    probs0 = [*psi0, *eta0, *iota0]
    return probs0, [1.5 * x + 0.1 * gen.normal(size=x.shape) for x in probs0]


def _ascend(model, gamma, settings, logits, meter, state):
    """Adam ascent on the exact gradient from ``logits`` for ``settings.iterations`` steps
    (one evaluation each); returns the restart's best ``(value, probs)``, starting from
    ``state["run"]``, which it keeps up to date."""
    run_best = state["run"]
    m1 = [np.zeros(x.shape) for x in logits]
    m2 = [np.zeros(x.shape) for x in logits]
    b1, b2, eps = 0.9, 0.999, 1e-8
    for it in range(1, settings.iterations + 1):
        probs = [_softmax(x) for x in logits]
        psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
        _spend(meter)
        J, grads = _evaluate(model, psi, eta, iota, gamma, grad=True)
        if J > run_best[0]:
            run_best = (J, [p.copy() for p in probs])
            state["run"] = run_best
        meter.tick(_DOING)
        flat = [grads[0][0], grads[0][1], grads[1][0], grads[1][1], grads[2][0], grads[2][1]]
        for j in range(6):
            g = _softmax_grad(probs[j], flat[j])
            m1[j] = b1 * m1[j] + (1 - b1) * g
            m2[j] = b2 * m2[j] + (1 - b2) * g * g
            step = m1[j] / (1 - b1**it) / (np.sqrt(m2[j] / (1 - b2**it)) + eps)
            logits[j] = logits[j] + settings.learning_rate * step  # ascent
    return run_best


def _checked(model: Any, horizon: Any, discount: Any, budget: Budget,
             progress: Any) -> tuple[DecPOMDP, int | None, float]:
    """:func:`_problem` as the harness's problem check."""
    return _problem(model, horizon, discount)


@planner("controllers", WORK_UNIT, allow_infinite=True, max_discount=_BELOW_ONE,
         problem=_checked)
def controllers(
    run: Run,
    *,
    n_nodes: int = 2,
    restarts: int = 8,
    iterations: int = 150,
    learning_rate: float = 0.2,
    local_search: int | None = None,
) -> Outcome:
    """Stochastic ``n_nodes``-node finite-state controllers, in the planner vocabulary.

    The search is :func:`optimize_controllers`'s: it maximises the controllers'
    *infinite-horizon* discounted value (whatever ``horizon`` is), from ``restarts``
    random starts; ``horizon`` only chooses what :attr:`PlanResult.value` reports. The
    vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``model`` a two-agent DecPOMDP (or TIDecPOMDP); ``horizon`` ``H >= 1`` (``value`` is
    the controllers' exact ``H``-step discounted score ``sum_{t<H} gamma^t E[r_t]``) or
    ``None`` (their infinite-horizon value); ``discount`` in ``[0, 1)`` (default: the
    model's); ``seed`` seeds the restarts; work is counted in evaluations
    (:data:`WORK_UNIT`), and without a work limit the search is still finite and
    deterministic (``restarts`` and ``iterations`` bound it); ``progress`` as for
    :func:`optimize_controllers`.

    Parameters
    ----------
    n_nodes, restarts, iterations, learning_rate, local_search : as for
        :func:`optimize_controllers`.

    Returns
    -------
    PlanResult
        ``policy``: a :class:`~decpomdp.planning.policies.acting.ControllerPolicy`; ``upper``:
        nan (no bound); ``optimal``: False; ``settings``: ``n_nodes``, ``restarts`` (run),
        ``seed``, ``infinite_horizon_value`` and ``score50`` (the exact 50-step score);
        ``stats``: the restarts' values and the options as run; ``extra``: the
        optimiser's :class:`ControllerResult` (arrays, infinite-horizon value,
        :meth:`ControllerResult.score`).

    Raises
    ------
    ConfigError
        Not two agents, a discount outside ``[0, 1)``, a bad horizon or setting.
    """
    settings = _settings(run.model, n_nodes, restarts, iterations, learning_rate, local_search)
    found = _search(run.model, run.discount, settings, run.rng, run.budget, run.progress)
    H = run.horizon
    score50 = found.score(50)
    value = found.value if H is None else score50 if H == 50 else found.score(H)
    stats = {
        "budget": found.budget,
        "restarts": found.restarts,
        "restarts_requested": settings.restarts,
        "restart_values": list(found.restart_values),
        "iterations": settings.iterations,
        "learning_rate": float(settings.learning_rate),
        "local_search": settings.local_search,
        "work_limit": run.budget.work_limit,
    }
    return Outcome(
        ControllerPolicy.from_result(found),
        float(value),
        budget=found.budget,
        stats=stats,
        settings={"n_nodes": found.n_nodes, "restarts": found.restarts, "seed": run.seed,
                  "infinite_horizon_value": float(found.value), "score50": float(score50)},
        extra=found,
    )
