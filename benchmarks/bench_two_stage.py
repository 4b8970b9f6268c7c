"""The two-stage game's payoff tables (FB-HSVI's last two stages), before and after.

Run: ``.venv/bin/python benchmarks/bench_two_stage.py [--repeats 7] [--types 22]``.

``TwoStageGame.payoffs`` builds, for an occupancy state with ``T x T`` joint types, the
table ``u(theta, (a, beta))`` over every pair of two-step trees (GridSmall: 125 trees per
agent, 15,625 joint trees, 7.6 million entries at ``T = 22``). It was 41% of a GridSmall
h7 search's time (cProfile, 60 s). ``previous`` below is the code before the change (a
transposed copy of the second-stage rewards, then a transposed copy of the table);
``current`` is ``TwoStageGame.payoffs`` (the kernel's columns ordered once, the table
written through a transposed view). Both are run side by side on the same random
occupancy states; the table prints the median seconds per call and their ratio, and
checks that the tables are equal.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp.planning.occupancy._terminal import TwoStageGame  # noqa: E402


def previous(game: TwoStageGame, P: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """The payoffs as computed before the change (``kernel``: columns (a, z, a'))."""
    m = game.m
    (A1, A2), (Z1, Z2) = m.n_actions, m.n_observations
    E1, E2 = game.onehot
    NB1, NB2 = E1.shape[0], E2.shape[0]
    flat = P.reshape(-1, m.n_states)
    n = flat.shape[0]
    reward = (flat @ m.R.T).reshape(n, A1, A2)
    W = (flat @ kernel).reshape(n, A1, A2, Z1, Z2, A1, A2)
    W = W.transpose(0, 1, 2, 3, 5, 4, 6).reshape(n * A1 * A2, Z1 * A1, Z2 * A2)
    G = np.matmul(np.matmul(E1, W), E2.T).reshape(n, A1, A2, NB1, NB2)
    U = reward[:, :, :, None, None] + game.gamma * G
    return np.ascontiguousarray(U.transpose(0, 1, 3, 2, 4)).reshape(n, -1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--problem", default="GridSmall")
    parser.add_argument("--types", type=int, nargs="+", default=[5, 12, 22])
    args = parser.parse_args(argv)
    model = decpomdp.load(args.problem).flatten()
    game = TwoStageGame(model, 1.0)
    S, A, Z = model.n_states, model.n_joint_actions, model.n_joint_observations
    kernel = np.ascontiguousarray(np.einsum("asy,ayz,by->sazb", model.T, model.O, model.R)
                                  .reshape(S, A * Z * A))
    rng = np.random.default_rng(0)
    print(f"{args.problem}: trees per agent {game.trees}; median of {args.repeats} calls each, "
          f"alternating, one thread\n")
    print("| types per agent | entries | previous (s) | current (s) | ratio | equal |")
    print("|---:|---:|---:|---:|---:|---|")
    for T in args.types:
        P = rng.dirichlet(np.ones(T * T * S)).reshape(T, T, S)
        times: dict[str, list[float]] = {"previous": [], "current": []}
        for _ in range(args.repeats):
            for name in ("previous", "current"):
                start = time.perf_counter()
                out = previous(game, P, kernel) if name == "previous" else game.payoffs(P)
                times[name].append(time.perf_counter() - start)
        equal = np.array_equal(previous(game, P, kernel), game.payoffs(P))
        old, new = (float(np.median(times[k])) for k in ("previous", "current"))
        print(f"| {T} | {out.size:,} | {old:.4f} | {new:.4f} | {old / new:.2f} | {equal} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
