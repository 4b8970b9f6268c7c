"""Speed of the learner: compiled vs reference engine on paper-grid.

Prints agent-steps per second of both engines measured in the same run, their
ratio, the wall time of the full-size compiled run (default 2,000 trials x
10,000 steps, the median of ``--repeats`` runs), the CPU time per agent-step with
the default Numba threads and with one, the machine's core count, the load average
(the machine may be shared), peak memory, and the arithmetic floor of an agent-step:
the kernel's count of operations (from the model's sizes and the mean belief support)
at this machine's best measured time per operation.

Run::

    .venv/bin/python benchmarks/bench_learner.py                  # the full size
    .venv/bin/python benchmarks/bench_learner.py --trials 200     # a quicker look
    .venv/bin/python benchmarks/bench_learner.py --cold-compile --json docs/data/bench/learner.json

``--cold-compile`` also times, in a child process with an empty ``NUMBA_CACHE_DIR``, the
CPU seconds of the first ``learn`` and the first ``evaluate`` (each compiles its kernel).
``--json PATH`` writes the record: the rows, every timed run, the operation count, the
floor, the command, the provenance (``decpomdp._provenance``), the CPU's family and the
compiler's target, the load average before and after and the seconds of the whole run
(docs/data/bench/learner.json is that record; scripts/bench_pages.py renders
docs/learner.md's numbers from it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

import decpomdp
from decpomdp._provenance import MeasuredRun
from decpomdp.learning import LearnerConfig, learn
from decpomdp.learning import reference as R
from decpomdp.learning.arrays import prepare

#: The wall-time target this script measures the full size against (2,000 x 10,000 in 30 s).
TARGET_SECONDS = 30.0
TARGET_SIZE = 2000 * 10_000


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


def operation_count(model, m: float) -> dict:
    """The arithmetic of one agent-step of ``_kernels/learner.py`` with the default config
    (natural actor, optimistic estimate, critic features ``b``), for a mean belief support
    of ``m`` states: flops (adds, subtractions and multiplies), divisions and exponentials.

    Per entry of the support's rows (``m`` rows of ``A`` joint actions): the row pass, 16
    (the lazy sync of ``theta`` and ``theta_bar``, 8; the sums ``b @ theta``,
    ``b @ theta_bar``, ``b @ w``, 6; ``b @ Q*``, 2), and the ``w`` update, 3. Per step: the
    two policies (``5 A + 6 c`` with ``c`` own actions), WoLF (``8 A + per + 4 c``), the
    critic (``6 m``) and the belief update: independent tracking (a TI model) is the local
    predicts (``2 X^2`` per agent), their product (``S``), prediction and likelihood
    (``5 S``), the normaliser (``S``) and the projection (``n S``); joint tracking is
    ``2 m S + 7 S``. Divisions: the normalised belief (``S``), the two policies
    (``A + 2 c``) and ``1 / t`` of each synced row (``m``). Exponentials: at most
    ``2 (A - 1)`` (``exp(0) = 1`` is not called).
    """
    S, A, n = model.n_states, model.n_joint_actions, model.n_agents
    c = float(np.mean(model.n_actions))
    per = A / c
    rows = m * A * (16 + 3) + 2 * m
    policy = 5 * A + 6 * c
    wolf = 8 * A + per + 4 * c + 3
    critic = 6 * m + 3
    if getattr(model, "is_transition_independent", False):
        X = np.asarray(model.n_local_states, dtype=float)
        belief = 2 * float(np.sum(X**2)) + S + 5 * S + S + n * S
        tracking = "independent"
    else:
        belief = 2 * m * S + 7 * S
        tracking = "joint"
    flops = rows + policy + wolf + critic + belief
    return {"support_rows": m, "tracking": tracking, "states": S, "joint_actions": A,
            "flops": flops, "flops_rows": m * A * (16 + 3), "flops_belief": belief,
            "divisions": S + A + 2 * c + m, "exp": 2 * (A - 1)}


# --- this machine's best time per operation, compiled as the kernel is (error_model="numpy", no
# fastmath, so no FMA contraction) ---

@njit(error_model="numpy")
def _arith(x, y, reps):
    """11 flops per entry (8 independent multiplies and adds, then 3), vectorisable."""
    for r in range(reps):
        c = 0.5 + r * 1e-12
        for i in range(x.size):
            v = x[i]
            y[i] = (v * c + 0.25) * (v * 0.75 + 0.125) + (v * 0.375 + 0.625) * (v * 0.875 + c)


@njit(error_model="numpy")
def _divide(x, y, reps):
    for r in range(reps):
        c = 1.0 + r * 1e-12
        for i in range(x.size):
            y[i] = c / x[i]


@njit(error_model="numpy")
def _exp(x, y, reps):
    for r in range(reps):
        c = 1.0 + r * 1e-12
        for i in range(x.size):
            y[i] = math.exp(x[i] * c)


def _best_ns(kernel, x, reps: int, per_entry: float, tries: int = 5) -> float:
    """The least CPU time per operation over ``tries`` calls (the calling thread's clock)."""
    y = np.empty_like(x)
    kernel(x, y, 1)  # compile
    best = math.inf
    for _ in range(tries):
        t = time.thread_time_ns()
        kernel(x, y, reps)
        best = min(best, (time.thread_time_ns() - t) / (reps * x.size * per_entry))
    return best


def operation_ns() -> dict:
    """Nanoseconds per flop, per division and per exponential: L1-resident loops of
    independent operations, the best of five."""
    rng = np.random.default_rng(0)
    x = rng.uniform(1.0, 2.0, 2048)
    return {"flop": _best_ns(_arith, x, 40_000, 11.0),
            "division": _best_ns(_divide, x, 20_000, 1.0),
            "exp": _best_ns(_exp, -x, 2_000, 1.0)}


def cpu_detail() -> dict:
    """The CPU's family and model (``/proc/cpuinfo``) and the compiler's target."""
    out: dict = {"family": None, "model": None, "avx512f": None}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key, value = key.strip(), value.strip()
        if key == "cpu family" and out["family"] is None:
            out["family"] = int(value)
        elif key == "model" and out["model"] is None:
            out["model"] = int(value)
        elif key == "flags" and out["avx512f"] is None:
            out["avx512f"] = "avx512f" in value.split()
    try:
        import llvmlite.binding as ll

        out["compiler_target"] = ll.get_host_cpu_name()
    except Exception:  # noqa: BLE001 - the record says it is unknown
        out["compiler_target"] = None
    return out


def cold_compile(problem: str) -> dict:
    """CPU seconds of the first ``learn`` and ``evaluate`` in a fresh process whose Numba
    cache is empty (each compiles its kernel)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, __file__, "--compile-child", problem], env=env,
                             capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _compile_child(problem: str) -> None:
    from decpomdp.evaluation import evaluate

    model = decpomdp.load(problem, discount=0.95)
    cpu, wall = time.process_time(), time.perf_counter()
    result = learn(model, steps=10, trials=2, seed=0)
    learn_cpu, learn_wall = time.process_time() - cpu, time.perf_counter() - wall
    cpu, wall = time.process_time(), time.perf_counter()
    evaluate(model, result)
    print(json.dumps({"learn_cpu": learn_cpu, "learn_wall": learn_wall,
                      "evaluate_cpu": time.process_time() - cpu,
                      "evaluate_wall": time.perf_counter() - wall}))


def _timed(model, trials: int, steps: int) -> dict:
    cpu = time.process_time()
    result = learn(model, steps=steps, trials=trials, seed=0)
    cpu = time.process_time() - cpu
    agent_steps = trials * steps * model.n_agents
    return {"trials": trials, "steps": steps, "threads": numba.get_num_threads(),
            "wall": result.seconds, "cpu": cpu, "agent_steps_per_s": agent_steps / result.seconds,
            "wall_ns": result.seconds / agent_steps * 1e9, "cpu_ns": cpu / agent_steps * 1e9}


def _rounded(value):
    if isinstance(value, float):
        return float(f"{value:.6g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default="paper-grid")
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed runs of the full size (the table gives the median)")
    parser.add_argument("--one-thread-trials", type=int, default=200,
                        help="trials of the one-thread run (its CPU time per agent-step)")
    parser.add_argument("--ref-trials", type=int, default=2)
    parser.add_argument("--ref-steps", type=int, default=1000)
    parser.add_argument("--cold-compile", action="store_true",
                        help="also time a cold compile (a child process, empty Numba cache)")
    parser.add_argument("--json", default=None, metavar="PATH",
                        help="write the record (rows, runs, floor, command, provenance) here")
    parser.add_argument("--compile-child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.compile_child:
        _compile_child(args.compile_child)
        return 0
    command = shlex.join([".venv/bin/python", "benchmarks/bench_learner.py",
                          *(sys.argv[1:] if argv is None else argv)])
    measured = MeasuredRun(command)  # the checkout, the clock and the load as it starts
    model = decpomdp.load(args.problem, discount=0.95)
    n = model.n_agents

    t = time.perf_counter()
    learn(model, steps=10, trials=2)  # compile, or load the Numba cache
    warmup = time.perf_counter() - t

    threads = numba.get_num_threads()
    runs = [_timed(model, args.trials, args.steps) for _ in range(args.repeats)]
    wall = statistics.median(r["wall"] for r in runs)
    comp_rate = args.steps * args.trials * n / wall
    cpu_ns = statistics.median(r["cpu_ns"] for r in runs)
    numba.set_num_threads(1)
    try:
        one = _timed(model, args.one_thread_trials, args.steps)
    finally:
        numba.set_num_threads(threads)
    ref = learn(model, steps=args.ref_steps, trials=args.ref_trials, seed=0, engine="reference")
    ref_rate = args.ref_steps * args.ref_trials * n / ref.seconds
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    count = operation_count(model, support_size(model))
    ns = operation_ns()
    floor_ns = (count["flops"] * ns["flop"] + count["divisions"] * ns["division"]
                + count["exp"] * ns["exp"])
    cores = os.cpu_count() or 1
    floor_rate = cores / (floor_ns * 1e-9)
    compile_cpu = cold_compile(args.problem) if args.cold_compile else None

    print(f"learner benchmark: {args.problem}, {cores} cores, numba threads {threads}, "
          f"load average {measured.load_before[0]:.1f} -> {os.getloadavg()[0]:.1f}, "
          f"Numba warm-up {warmup:.1f} s\n")
    print(f"| engine | trials x steps | wall s (median of {args.repeats}) | agent-steps/s "
          "| CPU ns per agent-step |")
    print("|---|---:|---:|---:|---:|")
    print(f"| compiled, {threads} threads | {args.trials} x {args.steps} | {wall:.2f} | "
          f"{comp_rate:,.0f} | {cpu_ns:.0f} |")
    print(f"| compiled, 1 thread | {one['trials']} x {one['steps']} | {one['wall']:.2f} | "
          f"{one['agent_steps_per_s']:,.0f} | {one['cpu_ns']:.0f} |")
    print(f"| reference | {args.ref_trials} x {args.ref_steps} | {ref.seconds:.2f} "
          f"| {ref_rate:,.0f} | |")
    print(f"\ncompiled / reference: {comp_rate / ref_rate:.0f}x")
    print("wall seconds of the runs: " + ", ".join(f"{r['wall']:.2f}" for r in runs))
    print(f"peak memory (max RSS): {peak_mb:.0f} MB")
    print(f"per agent-step: mean belief support {count['support_rows']:.1f} of "
          f"{count['states']} states; about {count['flops']:.0f} flops "
          f"({count['flops_rows']:.0f} on the support's rows, {count['flops_belief']:.0f} in "
          f"the belief update), {count['divisions']:.0f} divisions, at most {count['exp']} "
          "exponentials")
    print(f"best time per operation here: {ns['flop']:.4f} ns per flop, {ns['division']:.3f} "
          f"ns per division, {ns['exp']:.2f} ns per exp -> floor {floor_ns:.0f} ns per "
          f"agent-step, {floor_rate / 1e6:.2f} M agent-steps/s on {cores} cores; the kernel "
          f"is {cpu_ns / floor_ns:.1f}x above it")
    if compile_cpu is not None:
        print(f"cold compile: first learn {compile_cpu['learn_cpu']:.1f} s CPU, first "
              f"evaluate {compile_cpu['evaluate_cpu']:.1f} s CPU")
    target = TARGET_SECONDS * args.trials * args.steps / TARGET_SIZE
    verdict = "meets" if wall <= target else f"misses by {wall / target:.1f}x"
    print(f"target: {target:.1f} s for this size -> {verdict}")

    if args.json:
        record = measured.record(**{
            "what": "the learner's speed on paper-grid, compiled against reference, and the "
                    "arithmetic floor of an agent-step (benchmarks/bench_learner.py)",
            "cpu": cpu_detail(),
            "problem": args.problem, "agents": n, "cores": cores, "threads": threads,
            "repeats": args.repeats,
            "warmup_seconds": round(warmup, 2),
            "rows": [
                {"engine": "compiled", "threads": threads, "trials": args.trials,
                 "steps": args.steps, "wall_s": wall, "agent_steps_per_s": comp_rate,
                 "cpu_ns_per_agent_step": cpu_ns, "median_of": args.repeats},
                {"engine": "compiled", "threads": 1, "trials": one["trials"],
                 "steps": one["steps"], "wall_s": one["wall"],
                 "agent_steps_per_s": one["agent_steps_per_s"],
                 "cpu_ns_per_agent_step": one["cpu_ns"], "median_of": 1},
                {"engine": "reference", "threads": 1, "trials": args.ref_trials,
                 "steps": args.ref_steps, "wall_s": ref.seconds, "agent_steps_per_s": ref_rate,
                 "cpu_ns_per_agent_step": None, "median_of": 1},
            ],
            "compiled_vs_reference": comp_rate / ref_rate,
            "runs": runs,
            "peak_mb": peak_mb,
            "count": count,
            "ns_per_operation": ns,
            "floor": {"ns": floor_ns, "agent_steps_per_s": floor_rate, "cores": cores,
                      "kernel_vs_floor": cpu_ns / floor_ns},
            "target": {"seconds": target, "agent_steps_per_s": args.trials * args.steps * n
                       / target},
            "cold_compile_cpu_seconds": compile_cpu,
        })
        measured.write(args.json, _rounded(record))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
