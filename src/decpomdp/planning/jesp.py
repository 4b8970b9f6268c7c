"""JESP: joint equilibrium-based search for policies, with random restarts.

Nair, Tambe, Yokoo, Pynadath and Marsella, "Taming decentralized POMDPs: towards
efficient policy computation for multiagent settings", IJCAI 2003, section 4
(DP-JESP). From a random joint policy, each agent in turn replaces its policy
tree by an exact best response to the others' (:func:`best_response`, the
dynamic program over its own action-observation histories) until no agent can
improve: a Nash equilibrium of the joint policy, a local optimum. Random restarts
(seeded) keep the best equilibrium found. Every value reported is the exact
value of a real joint policy, so it never exceeds the optimum.
"""

from __future__ import annotations

import time

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning.best_response import best_response
from decpomdp.planning.evaluate import evaluate_policy
from decpomdp.planning.policy_tree import JointPolicy, history_offsets
from decpomdp.planning.result import PlanResult

__all__ = ["jesp", "random_policy"]


def random_policy(model: DecPOMDP, horizon: int, rng: RngLike = None) -> JointPolicy:
    """A joint policy with every action drawn uniformly at random."""
    gen = resolve_rng(rng)
    tables = tuple(
        gen.integers(0, a, size=int(history_offsets(z, horizon)[-1]))
        for a, z in zip(model.n_actions, model.n_observations)
    )
    return JointPolicy(tables, model.n_actions, model.n_observations, horizon)


@blas_single_threaded
def jesp(
    model: DecPOMDP,
    horizon: int,
    discount: float | None = None,
    *,
    restarts: int = 10,
    rng: RngLike = 0,
    max_rounds: int = 100,
    time_limit: float | None = None,
) -> PlanResult:
    """Best Nash-equilibrium joint policy over ``restarts`` random starts (DP-JESP).

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon : ``H >= 1``.
    discount : ``gamma`` (default: the model's).
    restarts : number of random initial joint policies (at least 1).
    rng : seed or Generator for the initial policies.
    max_rounds : cap on rounds of best responses per restart (each round lets
        every agent respond once); convergence usually takes a few.
    time_limit : seconds; no new restart starts after it (at least one runs).
    """
    model = model.flatten()
    if int(horizon) < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    if int(restarts) < 1:
        raise ValueError(f"restarts must be >= 1, got {restarts}")
    gamma = model.discount if discount is None else float(discount)
    gen = resolve_rng(rng)
    start = time.perf_counter()
    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    values: list[float] = []
    rounds_used: list[int] = []
    for _ in range(int(restarts)):
        if time_limit is not None and values and time.perf_counter() - start > time_limit:
            break
        policy = random_policy(model, horizon, gen)
        value = evaluate_policy(model, policy, gamma)
        rounds = 0
        for rounds in range(1, max_rounds + 1):  # noqa: B007 (kept: rounds used)
            improved = False
            for agent in range(model.n_agents):
                candidate, v = best_response(model, policy, agent, gamma)
                if v > value + 1e-10 * max(1.0, abs(value)):
                    policy, value, improved = candidate, v, True
            if not improved:
                break
        values.append(float(value))
        rounds_used.append(rounds)
        if value > best_value:
            best_value, best_policy = value, policy
    assert best_policy is not None  # at least one policy was evaluated
    return PlanResult(
        policy=best_policy,
        value=float(evaluate_policy(model, best_policy, gamma)),
        upper_bound=float("nan"),
        horizon=int(horizon),
        discount=gamma,
        method="jesp",
        optimal=False,
        seconds=time.perf_counter() - start,
        stats={"restarts": len(values), "restart_values": values, "rounds": rounds_used},
    )
