"""Speed of the learner: compiled vs reference engine on paper-grid (issue 3).

Prints agent-steps per second of both engines measured in the same run, their
ratio, the wall time of the full-size compiled run (default 2,000 trials x
10,000 steps), the machine's core count, the load average (the machine may
be shared), peak memory, and a count of the work per agent-step.

Run::

    .venv/bin/python benchmarks/bench_learner.py                  # the issue's full size
    .venv/bin/python benchmarks/bench_learner.py --trials 200     # a quicker look
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numba
import numpy as np

import decpomdp
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning import reference as R
from decpomdp.learning.arrays import prepare


def support_size(model, steps: int = 2000) -> float:
    """Mean number of non-zero belief entries along one reference trial."""
    arr = prepare(model, LearnerConfig())
    rng = np.random.default_rng(0)
    trial = R.new_trial(arr, rng.random())
    sizes = []
    for _ in range(steps):
        R.learning_step(arr, trial, rng.random(arr.draws_per_step))
        sizes += [np.count_nonzero(a.b) for a in trial.agents]
    return float(np.mean(sizes))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default="paper-grid")
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--ref-trials", type=int, default=2)
    parser.add_argument("--ref-steps", type=int, default=1000)
    args = parser.parse_args(argv)
    model = decpomdp.load(args.problem, discount=0.95)
    n = model.n_agents

    t = time.perf_counter()
    learn(model, steps=10, trials=2)  # compile, or load the Numba cache
    warmup = time.perf_counter() - t

    load_before = os.getloadavg()[0]
    cpu = time.process_time()
    comp = learn(model, steps=args.steps, trials=args.trials, seed=0)
    cpu = time.process_time() - cpu
    comp_rate = args.steps * args.trials * n / comp.seconds
    ref = learn(model, steps=args.ref_steps, trials=args.ref_trials, seed=0, engine="reference")
    ref_rate = args.ref_steps * args.ref_trials * n / ref.seconds
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    S, A = model.flatten().n_states, model.flatten().n_joint_actions
    m = support_size(model)
    # per agent-step: u = b@theta, u_bar, b@Q* (estimate), phi.w, the w update, b@w and
    # the row syncs of the lazy actor each touch m rows of A entries (about 2 flops each)
    sparse = 7 * m * A * 2
    belief = 12 * S  # local predicts, product, observation, normalise, project, product
    exps = 2 * (A - 1)  # two policies; exp(0) = 1 (each subset's max, the top subset) is skipped
    ns = comp.seconds / (args.steps * args.trials * n) * 1e9
    cores = os.cpu_count()

    print(f"learner benchmark: {args.problem}, {cores} cores, numba threads "
          f"{numba.get_num_threads()}, load average {load_before:.1f} -> "
          f"{os.getloadavg()[0]:.1f}, Numba warm-up {warmup:.1f} s\n")
    print("| engine | trials x steps | wall s | agent-steps/s |")
    print("|---|---:|---:|---:|")
    print(f"| compiled | {args.trials} x {args.steps} | {comp.seconds:.2f} | {comp_rate:,.0f} |")
    print(f"| reference | {args.ref_trials} x {args.ref_steps} | {ref.seconds:.2f} "
          f"| {ref_rate:,.0f} |")
    print(f"\ncompiled / reference: {comp_rate / ref_rate:.0f}x")
    print(f"compiled CPU time {cpu:.1f} s for {comp.seconds:.1f} s wall "
          f"({cpu / comp.seconds:.2f} cores busy)")
    print(f"peak memory (max RSS): {peak_mb:.0f} MB")
    print(f"per agent-step: {ns:.0f} ns wall, {ns * cpu / comp.seconds:.0f} ns CPU; mean belief "
          f"support {m:.1f} of {S} states; about {sparse + belief:.0f} flops "
          f"({sparse:.0f} on the support's rows of theta, w, Q*, {belief} in the belief "
          f"update) and at most {exps} exponentials")
    target = 30.0 * args.trials * args.steps / (2000 * 10_000)
    verdict = "meets" if comp.seconds <= target else f"misses by {comp.seconds / target:.1f}x"
    print(f"issue target: {target:.1f} s for this size -> {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
