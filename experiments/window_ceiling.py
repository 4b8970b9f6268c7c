"""What a window of own (action, observation) pairs can represent on Dec-Tiger: hand-made rules.

    .venv/bin/python experiments/window_ceiling.py [--episodes 20000] [--seed 1]

The ctde learner's agents act from a window of their last K own (action, observation) pairs
(docs/ctde.md). Its registrations stay far below Dec-Tiger's margin-3 counting controllers
(10.874, SPEC 7). This script scores, at the paper's criterion (50 steps from b0, gamma
0.95, the library's ``evaluate``), hand-made rules that each agent follows on its own
history since its own last opening (both agents the same rule):

- ``count M``: open the door away from the tiger side heard M times more than the other
  since its last opening (margin-M counting; unbounded memory);
- ``window K``: open when its last K listens since its last opening all heard the same side
  (a window rule);
- ``window-count K``: margin-3 counting over the last K listens only (what a window of K
  listens can count).

A rule in the window class scores at most what the best window policy scores, so the gap
between the window rules and counting bounds from below what a window of this size gives up.
"""

from __future__ import annotations

import argparse

import numpy as np

import decpomdp
from decpomdp.evaluation import evaluate

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2
HEAR_LEFT = 0


class HandRule:
    """Both agents follow ``rule(history) -> action`` on their listens since their last
    opening (``history``: +1 hear-left, -1 hear-right)."""

    n_agents = 2

    def __init__(self, rule):
        self.rule = rule
        self.history: list[list[int]] = [[], []]

    def reset(self, rng=None) -> None:
        self.history = [[], []]

    def act(self, u: np.ndarray) -> np.ndarray:
        return np.array([self.rule(h) for h in self.history], dtype=np.int64)

    def observe(self, actions, observations, reward) -> None:
        for i in range(2):
            if int(actions[i]) != LISTEN:
                self.history[i] = []
            else:
                self.history[i].append(1 if int(observations[i]) == HEAR_LEFT else -1)


def _open_away(count: int, margin: int) -> int:
    """Open the door away from the side heard ``margin`` times more (else listen)."""
    if count >= margin:
        return OPEN_RIGHT
    if count <= -margin:
        return OPEN_LEFT
    return LISTEN


def rules() -> dict[str, object]:
    out: dict[str, object] = {}
    for m in (2, 3, 4):
        out[f"count {m}"] = lambda h, m=m: _open_away(sum(h), m)
    for k in (2, 3, 4):
        out[f"window {k}"] = lambda h, k=k: (
            _open_away(sum(h[-k:]), k) if len(h) >= k and abs(sum(h[-k:])) == k else LISTEN)
    for k in (3, 5, 7, 10, 15, 50):
        out[f"window-count {k}"] = lambda h, k=k: _open_away(sum(h[-k:]), 3)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    tiger = decpomdp.load("dectiger")
    print(f"Dec-Tiger, 50 steps from b0, gamma 0.95, {args.episodes:,} test runs, "
          f"seed {args.seed}\n")
    print("| rule | mean | s.e. |\n|---|---:|---:|")
    for name, rule in rules().items():
        scores = evaluate(tiger, HandRule(rule), episodes=args.episodes, seed=args.seed,
                          discount=0.95).ravel()
        print(f"| {name} | {scores.mean():.3f} | {scores.std(ddof=1) / np.sqrt(scores.size):.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
