"""The compiled two-agent branch and bound's set-up (FB-HSVI's games), before and after.

Run: ``.venv/bin/python benchmarks/bench_best_two.py [--repeats 5] [--work 1000]``.

``best_policy`` solves the two-stage games of a GridSmall search (125 two-step trees per
agent: 7.6 million payoffs at 22 types per agent) about 2.4 times per BG solution. Before
the change, its set-up was NumPy: a transposed copy of the game when the second agent is
branched on, the maxima, a transposed copy minus them, alternating best responses by
fancy indexing (cProfile of GridSmall h7 at 1,500 BG solutions: array copies and
reshapes 3.2 of its 7.9 s). ``previous`` below is that code; ``current`` is
``best_policy``, whose compiled ``_prepare`` and ``_alternate`` read the game with the
swap folded in. Both are timed side by side on the games a GridSmall h7 search solves
(recorded from the search, each with the threshold it was asked with); the table prints
the median seconds per pass over them and the ratio, and checks that both return the
same score and policy for every game.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp.planning._budgeting import Meter  # noqa: E402
from decpomdp.planning.occupancy import _kernels as OK  # noqa: E402


def previous_two(u, sizes, actions, weights, threshold):
    """``best_two`` as it was before the change (NumPy set-up, compiled search)."""
    (T1, T2), (M1, M2) = sizes, actions
    U = np.asarray(u, dtype=np.float64).reshape(T1, T2, M1, M2)
    alt_score, alt1, alt2 = OK._alternating(U)
    best = np.array([threshold], dtype=np.float64)
    best_assign = np.zeros(T1, dtype=np.int64)
    state = np.array([0, 0], dtype=np.int64)
    if alt_score > threshold:
        best[0], best_assign[:], state[1] = alt_score, alt1, 1
    Mx = U.max(axis=2)
    Ut = np.ascontiguousarray(U.transpose(0, 2, 1, 3) - Mx[:, None])
    order = np.argsort(-np.asarray(weights).reshape(T1, T2).sum(axis=1), kind="stable")
    C = np.empty((T1 + 1, T2, M2))
    C[0] = Mx.sum(axis=0)
    pos, nchild = np.zeros(T1, dtype=np.int64), np.zeros(T1, dtype=np.int64)
    children, cbound = np.zeros((T1, M1), dtype=np.int64), np.zeros((T1, M1))
    assign = np.zeros(T1, dtype=np.int64)
    removed = OK._dominated(Ut)
    OK._expand(Ut, order, C, 0, children, cbound, nchild, best[0],
               1e-12 * max(1.0, abs(best[0])) if np.isfinite(best[0]) else 0.0, removed)
    meter = Meter(None)
    while not OK._search(Ut, order, C, state, pos, nchild, children, cbound, assign, best,
                         best_assign, OK._CHUNK, removed):
        meter.tick("solving a Bayesian game")
    if not state[1]:
        return None
    x1 = best_assign.copy()
    if np.array_equal(x1, alt1) and best[0] == alt_score:
        return alt_score, (x1, alt2)
    final = Mx.sum(axis=0) + Ut[np.arange(T1), x1].sum(axis=0)
    return float(best[0]), (x1, final.argmax(axis=1))


def previous(u, sizes, actions, weights, threshold):
    """``best_policy`` before the change: a transposed copy when agent 2 is branched on."""
    (T1, T2), (M1, M2) = sizes, actions
    if T1 * M1 <= T2 * M2:
        return previous_two(u, sizes, actions, weights, threshold)
    swapped = np.asarray(u).reshape(T1, T2, M1, M2).transpose(1, 0, 3, 2).reshape(
        T2 * T1, M2 * M1)
    w = np.asarray(weights).reshape(T1, T2).T.reshape(-1)
    found = previous_two(swapped, (T2, T1), (M2, M1), w, threshold)
    return None if found is None else (found[0], (found[1][1], found[1][0]))


def same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return a[0] == b[0] and all(np.array_equal(x, y) for x, y in zip(a[1], b[1]))


def recorded_games(problem: str, horizon: int, work: int) -> list[tuple]:
    """The games a search's ``best_policy`` calls solve, with their thresholds, as asked."""
    from decpomdp.planning import plan
    from decpomdp.planning.occupancy import _search as occupancy

    games: list[tuple] = []
    solve = occupancy.best_policy

    def record(u, sizes, actions, weights, threshold=-np.inf, meter=None):
        games.append((np.array(u), tuple(sizes), tuple(actions), np.array(weights),
                      float(threshold)))
        return solve(u, sizes, actions, weights, threshold, meter)

    occupancy.best_policy = record
    try:
        plan(decpomdp.load(problem), horizon, "fbhsvi", discount=1.0, work_limit=work)
    finally:
        occupancy.best_policy = solve
    return games


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--problem", default="GridSmall")
    parser.add_argument("--horizon", type=int, default=7)
    parser.add_argument("--work", type=int, default=1000, help="BG solutions of the search")
    args = parser.parse_args(argv)
    games = recorded_games(args.problem, args.horizon, args.work)
    actions = decpomdp.load(args.problem).n_actions
    two = [g for g in games if g[2] != tuple(actions)]  # two-step trees, not actions
    rest = [g for g in games if g[2] == tuple(actions)]
    print(f"{args.problem} h{args.horizon}, the {len(games)} games of a search of {args.work} "
          f"BG solutions, each solved with the threshold it was asked with; median of "
          f"{args.repeats} passes over each group, alternating, one thread\n")
    print("| games | calls | largest payoff table | previous (s) | current (s) | ratio "
          "| same results |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for label, group in (("two-stage (two-step trees)", two), ("decision rules", rest)):
        if not group:
            continue
        times: dict[str, list[float]] = {"previous": [], "current": []}
        for _ in range(args.repeats):
            for name in ("previous", "current"):
                solve = previous if name == "previous" else OK.best_policy
                start = time.perf_counter()
                for u, sizes, actions, w, threshold in group:
                    solve(u, sizes, actions, w, threshold)
                times[name].append(time.perf_counter() - start)
        equal = all(same(previous(*g), OK.best_policy(*g)) for g in group)
        old, new = (float(np.median(times[k])) for k in ("previous", "current"))
        largest = max(g[0].size for g in group)
        print(f"| {label} | {len(group)} | {largest:,} | {old:.3f} | {new:.3f} "
              f"| {old / new:.2f} | {equal} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
