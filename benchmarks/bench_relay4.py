"""relay4: why MBDP and small controllers miss what JESP finds, and what a periodic policy reaches.

Run: ``.venv/bin/python benchmarks/bench_relay4.py`` (every part, gamma 0.95, horizon 8,
MBDP with K = 3, 5, 8, controllers of 1 and 2 nodes, the periodic planner at 50 steps), or
choose: ``--parts portfolio selection controllers periodic --horizon 8 --discount 0.95
--max-trees 3 5 8 --nodes 1 2 --long-horizon 50 --periods 6 7 8 --restarts 20
--seeds 0 1 2 --monte-carlo 20000 --seed 0``. ``--record PATH`` also adds the run's command
and printed tables to a JSON record (docs/data/relay4.json: docs/relay4.md quotes its tables,
and tests/test_relay4_doc.py checks that every table on the page is one of the record's).

Four tables:

``portfolio``
    MBDP at the horizon, per ``K`` and stage ``t``: the distinct beliefs the heuristic
    portfolio samples, how far the optimal policy's joint beliefs lie from them (L1 to the
    nearest), the trees kept (and how many behave differently: trees that differ only after
    an observation their action cannot produce act alike), and how many of the optimal
    policy's subtrees (from ``--method exact``) are among the kept trees. Then the value of
    MBDP's policy, and of one MBDP pass that selects at the optimal policy's own beliefs
    (every agent's own belief and every joint belief it reaches) instead of the portfolio's.
``selection``
    The optimal policy against MBDP's selection rule, stage by stage: each stage's candidates
    built from the optimal policy's own trees of the next stage, selected at the optimal
    policy's own beliefs. Per stage: the joint nodes it reaches, at how many (and what
    probability mass) its joint subtree is a best joint candidate there, the largest loss
    ``max_q b_q . V(q*) - b_q . V(q_opt)`` and which joint action the best candidate takes
    there, and how many of its subtrees are the agent's part of a best joint candidate at
    some belief (a joint one, or the agent's own), i.e. could be kept by the rule.
``controllers``
    Every deterministic controller pair of ``N`` nodes (start node 0), evaluated exactly:
    the best infinite-horizon value, the best ``H``-step and 50-step scores, beside what the
    controllers planner's gradient ascent finds (its default restarts).
``periodic``
    The periodic planner (``--method periodic``) at ``--long-horizon`` steps for each period
    and seed: the exact value of the whole policy (optionally confirmed by ``--monte-carlo`` runs),
    each period's value from its own start distribution, the searches and best responses
    spent and the seconds.
"""

from __future__ import annotations

import os

# OpenBLAS threads spin on a shared machine and slow the small matrix products
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import io  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp.budget import resolve_budget  # noqa: E402
from decpomdp.models.joint import component_table  # noqa: E402
from decpomdp.planning import plan  # noqa: E402
from decpomdp.planning._budgeting import Meter  # noqa: E402
from decpomdp.planning.mbdp._options import _check_options  # noqa: E402
from decpomdp.planning.mbdp._passes import _dp  # noqa: E402
from decpomdp.planning.mbdp.backup import Problem, backup, search, stage_values  # noqa: E402
from decpomdp.planning.mbdp.beliefs import policy_beliefs, sample_beliefs  # noqa: E402
from decpomdp.planning.mbdp.policy import MBDPPolicy, evaluate_mbdp, occupancy  # noqa: E402
from decpomdp.planning.policies.evaluate import joint_action_table  # noqa: E402
from decpomdp.planning.policies.trees import PolicyGraph  # noqa: E402

PARTS = ("portfolio", "selection", "controllers", "periodic")


def optimal_trees(model, horizon: int, gamma: float) -> tuple[MBDPPolicy, float]:
    """The optimal joint policy (GMAA*-ICE) as an MBDP policy: its graph's nodes as trees."""
    result = plan(model, horizon, "exact", discount=gamma)
    g = PolicyGraph.from_policy(result.policy)
    n = model.n_agents
    policy = MBDPPolicy([[g.actions[k][t] for k in range(n)] for t in range(horizon)],
                        [[g.successors[k][t] for k in range(n)] for t in range(horizon - 1)],
                        [0] * n, model.n_actions, model.n_observations)
    return policy, float(result.value)


def possible_observations(model) -> list[np.ndarray]:
    """Per agent ``(|A^k|, |Z^k|)``: whether own observation ``z`` can follow own action ``a``
    (for some action of the others and some state)."""
    ac, zc = component_table(model.n_actions), component_table(model.n_observations)
    seen = model.O.sum(axis=1) > 0  # (A, Z): joint observation possible after joint action
    out = []
    for k in range(model.n_agents):
        table = np.zeros((model.n_actions[k], model.n_observations[k]), dtype=bool)
        for a, z in zip(*np.nonzero(seen)):
            table[ac[a, k], zc[z, k]] = True
        out.append(table)
    return out


def behaviours(policy: MBDPPolicy, possible: list[np.ndarray], intern: dict) -> list[list[list]]:
    """Per stage and agent, each tree's behaviour id (shared through ``intern``): its action
    and its successors' ids after the observations that action can produce."""
    H, n = policy.horizon, policy.n_agents
    ids: list[list[list]] = [[[] for _ in range(n)] for _ in range(H)]
    for t in range(H - 1, -1, -1):
        for k in range(n):
            for q, a in enumerate(policy.actions[t][k]):
                after = () if t == H - 1 else tuple(
                    ids[t + 1][k][int(policy.next[t][k][q, z])]
                    for z in np.flatnonzero(possible[k][a]))
                ids[t][k].append(intern.setdefault((t, k, int(a), after), len(intern)))
    return ids


def value_vectors(P: Problem, policy: MBDPPolicy) -> list[np.ndarray]:
    """``V[t] (K_t^1, ..., K_t^n, S)`` of every joint tree of every stage, and ``V[H] = 0``."""
    H = policy.horizon
    V = [np.zeros((1,) * P.n + (P.S,))] * (H + 1)
    for t in range(H - 1, -1, -1):
        maps = [policy.next[t][k] if t < H - 1
                else np.zeros((policy.actions[t][k].size, P.Z[k]), np.int64) for k in range(P.n)]
        V[t] = stage_values(P, list(policy.actions[t]), maps, V[t + 1])
    return V


def portfolio_table(model, gamma: float, H: int, Ks: list[int], seed: int,
                    opt: MBDPPolicy) -> None:
    P = Problem(model, gamma)
    possible = possible_observations(model)
    opt_beliefs = {t: Pt for t, Pt, _ in occupancy(model, opt)}
    reach = [[_own_mass(opt_beliefs[t], opt.n_trees(t), k) > 1e-12 for k in range(P.n)]
             for t in range(H)]
    print(f"{'K':>3}{'t':>3}{'portfolio':>10}{'farthest':>9}{'kept':>6}{'behave':>7}"
          f"{'optimal kept':>13}")
    summary = []
    for K in Ks:
        result = plan(model, H, "mbdp", discount=gamma, max_trees=K, seed=seed)
        opts = _check_options(K, None, None, 4, 0.5, True, 1, 0)
        port = sample_beliefs(P, H, K * opts.belief_tries, opts.weights,
                              opts.own_belief_probability, np.random.default_rng(seed))
        intern: dict = {}
        opt_ids = behaviours(opt, possible, intern)
        opt_ids = [[[i for q, i in enumerate(opt_ids[t][k]) if reach[t][k][q]]
                    for k in range(P.n)] for t in range(H)]
        ids = behaviours(result.policy, possible, intern)
        for t in range(H):
            pts = np.unique(np.round(port[t], 12), axis=0)
            Pt = opt_beliefs[t]
            live = Pt.sum(axis=1) > 1e-12
            joint = Pt[live] / Pt[live].sum(axis=1, keepdims=True)
            far = max(float(np.abs(pts - b).sum(axis=1).min()) for b in joint)
            kept = sum(len(x) for x in ids[t])
            behave = sum(len(set(x)) for x in ids[t])
            hit = sum(len(set(opt_ids[t][k]) & set(ids[t][k])) for k in range(P.n))
            total = sum(len(set(opt_ids[t][k])) for k in range(P.n))
            print(f"{K:>3}{t:>3}{len(pts):>10}{far:>9.3f}{kept:>6}{behave:>7}"
                  f"{f'{hit}/{total}':>13}")
        budget = resolve_budget(None, None, None, None)
        points = policy_beliefs(model, opt, 10**6)
        own, _ = _dp(P, H, points, opts, budget, Meter(budget, every=8, work=1), None)
        summary.append((K, result.value, evaluate_mbdp(model, own, gamma)))
    print(f"\n{'K':>3}{'MBDP (defaults)':>17}{'one pass at the optimal beliefs':>33}")
    for K, v, w in summary:
        print(f"{K:>3}{v:>17.4f}{w:>33.4f}")


def _own_mass(Pt: np.ndarray, sizes: tuple[int, ...], k: int) -> np.ndarray:
    """``(K_t^k,)``: the probability that agent ``k`` is in each of its trees."""
    full = Pt.reshape(sizes + (-1,))
    return full.sum(axis=tuple(j for j in range(len(sizes) + 1) if j != k))


def _code(a: int, m: np.ndarray, Kn: int, Zk: int) -> int:
    """A candidate's code in :func:`decpomdp.planning.mbdp.backup.search`."""
    return int(a) * Kn**Zk + int(np.ravel_multi_index(tuple(m), (Kn,) * Zk))


def selection_table(model, gamma: float, opt: MBDPPolicy) -> None:
    P = Problem(model, gamma)
    H = opt.horizon
    V = value_vectors(P, opt)
    names = [model.action_names[k] for k in range(P.n)]
    print(f"{'t':>3}{'nodes':>6}{'best':>6}{'mass':>7}{'P(miss)':>8}{'loss':>8}  "
          f"{'best there':<20}{'keepable':>9}")
    for t, Pt, _ in occupancy(model, opt):
        sizes, Kn = opt.n_trees(t), V[t + 1].shape[:-1]
        full = Pt.reshape(sizes + (P.S,))
        codes = [[_code(opt.actions[t][k][q], opt.next[t][k][q] if t < H - 1
                        else np.zeros(P.Z[k], np.int64), Kn[k], P.Z[k])
                  for q in range(sizes[k])] for k in range(P.n)]
        keepable = [set() for _ in range(P.n)]
        reached = [set() for _ in range(P.n)]
        n_nodes = n_best = 0
        mass, miss = 0.0, (0.0, 0.0, "")  # the most probable node where it is not best
        for q in np.ndindex(*sizes):
            w = float(full[q].sum())
            if w <= 1e-12:
                continue
            b = full[q] / w
            bk = backup(P, b, V[t + 1])
            best, acts, _, _, _ = search(P, bk, Kn, None)
            gap = best - float(V[t][q] @ b)
            n_nodes += 1
            if gap <= 1e-9:
                n_best, mass = n_best + 1, mass + w
            elif w > miss[0]:
                miss = (w, gap, " ".join(names[k][acts[k]] for k in range(P.n)))
            for k in range(P.n):
                reached[k].add(q[k])
                cand, vals = search(P, bk, Kn, None, k)[3:]
                if vals[cand == codes[k][q[k]]].max() >= best - 1e-9:
                    keepable[k].add(q[k])
        for k in range(P.n):  # the agent's own belief in each of its trees
            own = full.sum(axis=tuple(j for j in range(P.n) if j != k))
            for qk in reached[k]:
                b = own[qk] / own[qk].sum()
                bk = backup(P, b, V[t + 1])
                cand, vals = search(P, bk, Kn, None, k)[3:]
                if vals[cand == codes[k][qk]].max() >= vals.max() - 1e-9:
                    keepable[k].add(qk)
        keep = sum(len(x) for x in keepable)
        total = sum(len(x) for x in reached)
        where = (f"{miss[0]:>8.3f}{miss[1]:>8.3f}  {miss[2]:<20}" if miss[2]
                 else f"{'-':>8}{'-':>8}  {'':<20}")
        print(f"{t:>3}{n_nodes:>6}{n_best:>6}{mass:>7.3f}{where}{f'{keep}/{total}':>9}")


def _controllers(model, N: int):
    """Every deterministic N-node controller of each agent (start node 0): ``(acts, nexts)``."""
    out = []
    for k in range(model.n_agents):
        A, Z = model.n_actions[k], model.n_observations[k]
        acts = np.array(list(itertools.product(range(A), repeat=N)), dtype=np.int64)
        nexts = np.array(list(itertools.product(range(N), repeat=N * Z)),
                         dtype=np.int64).reshape(-1, N, Z)
        out.append((np.repeat(acts, len(nexts), axis=0), np.tile(nexts, (len(acts), 1, 1))))
    return out


def enumerate_controllers(model, N: int, gamma: float, horizons: tuple[int, ...],
                          chunk: int = 4096) -> tuple[int, float, list[float]]:
    """Controllers per agent, the best infinite-horizon value and the best score at each of
    ``horizons`` over every deterministic pair (start node 0 in both)."""
    (a1, n1), (a2, n2) = _controllers(model, N)
    S, Q = model.n_states, N * N
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    K = np.einsum("ast,atz->aszt", model.T, model.O)  # (A, S, Z, S)
    q1, q2 = np.divmod(np.arange(Q), N)
    pairs = np.array(list(itertools.product(range(len(a1)), range(len(a2)))), dtype=np.int64)
    best_inf, best_h = -np.inf, [-np.inf] * len(horizons)
    start = np.zeros(Q * S)
    start[:S] = model.b0
    for lo in range(0, len(pairs), chunk):
        i, j = pairs[lo:lo + chunk].T
        a = ja[a1[i][:, q1], a2[j][:, q2]]  # (B, Q)
        nq = n1[i][:, q1][:, :, zc[:, 0]] * N + n2[j][:, q2][:, :, zc[:, 1]]  # (B, Q, Z)
        onehot = np.eye(Q)[nq]  # (B, Q, Z, Q)
        M = np.einsum("bqszt,bqzp->bqspt", K[a], onehot).reshape(-1, Q * S, Q * S)
        r = model.R[a].reshape(-1, Q * S)  # (B, Q*S)
        V = np.linalg.solve(np.eye(Q * S)[None] - gamma * M, r[..., None])[..., 0]
        best_inf = max(best_inf, float((V @ start).max()))
        x = np.broadcast_to(start, r.shape).copy()
        total = np.zeros(len(i))
        for t in range(max(horizons)):
            total += gamma**t * np.einsum("bi,bi->b", x, r)
            if t + 1 in horizons:
                h = horizons.index(t + 1)
                best_h[h] = max(best_h[h], float(total.max()))
            x = np.einsum("bi,bij->bj", x, M)
    return len(a1), best_inf, best_h


def controllers_table(model, gamma: float, H: int, nodes: list[int], seed: int) -> None:
    horizons = (H, 50) if H != 50 else (50,)
    head = "".join(f"{f'best {h}-step':>14}" for h in horizons)
    print(f"{'N':>3}{'search':>13}{'per agent':>10}{'infinite':>10}{head}{'seconds':>9}")
    for N in nodes:
        started = time.perf_counter()
        count, inf, scores = enumerate_controllers(model, N, gamma, horizons)
        cells = "".join(f"{s:>14.4f}" for s in scores)
        print(f"{N:>3}{'all determ.':>13}{count:>10}{inf:>10.4f}{cells}"
              f"{time.perf_counter() - started:>9.1f}")
        started = time.perf_counter()
        found = plan(model, H, "controllers", discount=gamma, n_nodes=N, seed=seed)
        scores = [found.value, found.settings["score50"]][:len(horizons)]
        cells = "".join(f"{s:>14.4f}" for s in scores)
        print(f"{N:>3}{'gradient':>13}{'-':>10}"
              f"{found.settings['infinite_horizon_value']:>10.4f}{cells}"
              f"{time.perf_counter() - started:>9.1f}")


def periodic_table(model, gamma: float, H: int, periods: list[int], restarts: int,
                   seeds: list[int], monte_carlo: int) -> None:
    from decpomdp.evaluation import evaluate
    from decpomdp.statistics import Summary

    print(f"{'period':>7}{'seed':>5}{'value':>10}{'monte carlo':>18}  {'period values':<48}"
          f"{'searches':>9}{'work':>6}{'seconds':>9}")
    for k, seed in itertools.product(periods, seeds):
        started = time.perf_counter()
        r = plan(model, H, "periodic", discount=gamma, period=k, restarts=restarts, seed=seed)
        seconds = time.perf_counter() - started
        mc = "-"
        if monte_carlo:
            scores = evaluate(model, r.policy, test_steps=H, episodes=monte_carlo,
                              discount=gamma, seed=seed + 1)
            mc = str(Summary.of(scores))
        vals = " ".join(f"{v:.2f}" for v in r.stats["period_values"])
        print(f"{k:>7}{seed:>5}{r.value:>10.4f}{mc:>18}  {vals:<48}{r.stats['searches']:>9}"
              f"{r.work:>6}{seconds:>9.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default="relay4")
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS))
    parser.add_argument("--horizon", type=int, default=8)
    parser.add_argument("--discount", type=float, default=0.95)
    parser.add_argument("--max-trees", nargs="+", type=int, default=[3, 5, 8])
    parser.add_argument("--nodes", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--long-horizon", type=int, default=50)
    parser.add_argument("--periods", nargs="+", type=int, default=[8])
    parser.add_argument("--restarts", type=int, default=20)
    parser.add_argument("--seeds", nargs="+", type=int, default=None,
                        help="the periodic planner's seeds (default: --seed)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--record", default=None, metavar="PATH",
                        help="add this run's command and tables to the JSON record at PATH")
    args = parser.parse_args()
    if args.record is None:
        run(args)
        return
    out = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, out)):
        run(args)
    record(args.record, " ".join(["benchmarks/bench_relay4.py", *sys.argv[1:]]), out.getvalue())


class _Tee(io.TextIOBase):
    """Writes to both streams (the terminal and the record's buffer)."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)


def record(path: str, command: str, output: str) -> None:
    """Add (or replace) ``command``'s run in the record at ``path``, written atomically."""
    from decpomdp._atomic import atomic_write_text
    from decpomdp._provenance import provenance

    target = Path(path)
    runs = json.loads(target.read_text())["runs"] if target.exists() else []
    runs = [r for r in runs if r["command"] != command]
    runs.append({"command": command, "provenance": provenance(command), "output": output})
    atomic_write_text(target, json.dumps({"runs": runs}, indent=1) + "\n")


def run(args: argparse.Namespace) -> None:
    """Print the tables ``args.parts`` name."""

    model = decpomdp.load(args.problem).flatten()
    gamma, H = args.discount, args.horizon
    opt = None
    if {"portfolio", "selection"} & set(args.parts):
        opt, value = optimal_trees(model, H, gamma)
        print(f"{args.problem}, H = {H}, gamma = {gamma:g}: the optimal value {value:.4f} "
              f"(GMAA*-ICE), trees per stage {[list(opt.n_trees(t)) for t in range(H)]}\n")
    if "portfolio" in args.parts:
        portfolio_table(model, gamma, H, args.max_trees, args.seed, opt)
        print()
    if "selection" in args.parts:
        selection_table(model, gamma, opt)
        print()
    if "controllers" in args.parts:
        controllers_table(model, gamma, H, args.nodes, args.seed)
        print()
    if "periodic" in args.parts:
        periodic_table(model, gamma, args.long_horizon, args.periods, args.restarts,
                       args.seeds or [args.seed], args.monte_carlo)


if __name__ == "__main__":
    main()
