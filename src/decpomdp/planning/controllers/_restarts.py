"""The restarts of the controller search (private to :mod:`~decpomdp.planning.controllers.planner`).

Each restart (:func:`_start`) either draws random deterministic controllers and improves them
by iterated local search over deterministic controllers (:func:`_local_search`,
:func:`_hill_climb`), or draws stochastic logits; then Adam ascends the exact gradient from
there (:func:`_ascend`). :func:`_restarts` runs them all, keeping the best controllers so far
in a ``state`` dict, so that a budget that ends the search leaves them behind. Every
evaluation spends one unit of work first (:func:`_spend`).
"""

from __future__ import annotations

import numpy as np

from decpomdp.planning._budgeting import Meter
from decpomdp.planning.controllers._system import _evaluate


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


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
