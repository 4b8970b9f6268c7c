"""The paper's evaluation protocol (paper §4, Table 1; SPEC 6).

A *trial* is a fresh learner with its own seed that learns for ``steps``
steps; its policies are then frozen and tested once for ``test_steps`` steps
from a start state drawn from ``b0`` (beliefs restarted at ``b0``, still
updated). Its score is ``sum_{t<test_steps} gamma^t r_t``. Table 1 is the mean
over ``trials`` independent trials per problem, beside reference rows measured
on the same score with the same number of test runs and the same seeds:

- ``init_only``: the untrained optimistic initialisation (0 learning steps);
- ``random``: uniform random policies (``theta = 0``);
- ``mmdp_bound``: the fully observable, centralized optimum of the 50-step
  score (exact, by backward induction; an upper bound), also simulated;
- ``pomdp_lower``, ``pomdp_upper``: the centralized POMDP bound (all agents share
  their observations: an upper bound on every decentralized policy, tighter than
  the MMDP), bracketed by point-based lower and upper bounds;
- ``planner``: the 50-step score of the best decentralized policy the library's
  planners find (MBDP, finite-state controllers), exact for that policy.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from decpomdp import simulate
from decpomdp._cache import ResultCache
from decpomdp._rng import resolve_rng
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig, LearnResult, learn
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.planning import solve_mmdp_finite
from decpomdp.problems import load

__all__ = [
    "PAPER_VALUES",
    "ProtocolConfig",
    "ProblemRow",
    "Reproduction",
    "AblationRow",
    "ABLATIONS",
    "run_problem",
    "reference_rows",
    "reproduce",
    "run_ablations",
    "simulate_mmdp",
]

#: Table 1 of the paper: average total discounted reward of a 50-step run.
PAPER_VALUES = {"paper-grid": 34.001, "dectiger": 11.049}

#: Default work budgets of the reference rows (SPEC 10): the planner row's controller
#: search per size (in evaluations of a 2-node controller pair on an 81-state model,
#: :func:`controller_work`) and the centralized bound (point backups). With these, every
#: Dec-Tiger search and the grid's 2-node search run to their end, the grid's 5-node
#: search stops where 20 s of an unloaded machine stopped it (about 80 evaluations),
#: and the bound converges on both problems (the grid needs 5.3 million backups).
PLANNER_WORK = 20_000
BOUND_WORK = 10_000_000

#: Size of the linear system of the work unit of :data:`PLANNER_WORK` (2 nodes squared
#: times the grid's 81 states): one evaluation solves a system of ``N**2 * S`` unknowns.
_UNIT_SYSTEM = 2**2 * 81


def controller_work(limit: int, n_nodes: int, n_states: int) -> int:
    """Evaluations of ``n_nodes``-node controllers on ``n_states`` states that ``limit``
    units buy: an evaluation solves ``N**2 S`` equations, at a cost cubic in their number,
    so ``limit // ceil((N**2 S / 324)**3)`` (at least 1)."""
    scale = math.ceil((n_nodes**2 * n_states / _UNIT_SYSTEM) ** 3)
    return max(1, int(limit) // max(1, scale))


Model = DecPOMDP | TIDecPOMDP


@dataclass(frozen=True)
class ProtocolConfig:
    """Settings of the reproduction (SPEC 6); defaults are the paper's protocol."""

    trials: int = field(default=2000, metadata={"doc": "independent trials per problem"})
    steps: int = field(default=10_000, metadata={"doc": "learning steps per trial"})
    test_steps: int = field(default=50, metadata={"doc": "length of the test run"})
    seed: int = field(default=0, metadata={"doc": "run seed; trial i uses child i of it"})
    discount: float = field(default=0.95, metadata={"doc": "gamma for both problems (SPEC 3)"})
    greedy: bool = field(
        default=False, metadata={"doc": "test with greedy instead of sampled actions"}
    )
    reading: Literal["trials", "one-policy"] = field(
        default="trials",
        metadata={
            "doc": "'trials': one test run per independently learned policy (SPEC 6); "
            "'one-policy': one learned policy tested over `trials` runs (the paper's other reading)"
        },
    )
    planner_sizes: str = field(
        default="2,5",
        metadata={
            "doc": "controller sizes (nodes per agent, comma-separated) tried for the planner "
            "row, the best 50-step score kept ('' or '0': skip the row)"
        },
    )
    planner_time_limit: float = field(
        default=600.0,
        metadata={"doc": "safety stop: seconds of controller search per size and problem (a "
                  "row it stops depends on the machine, says so, and is not cached)"},
    )
    planner_work_limit: int = field(
        default=PLANNER_WORK,
        metadata={"doc": "controller search per size and problem, in evaluations of 2-node "
                  "controllers on 81 states (larger systems cost more units): the row's "
                  "deterministic budget"},
    )
    bound_time_limit: float = field(
        default=1800.0,
        metadata={
            "doc": "safety stop: seconds for the centralized POMDP bound per problem (0: skip "
            "the row; a row it stops depends on the machine, says so, and is not cached)"
        },
    )
    bound_work_limit: int = field(
        default=BOUND_WORK,
        metadata={
            "doc": "point backups of the centralized POMDP bound per problem: the row's "
            "deterministic budget; it stops earlier once upper - lower <= 1% of |upper|"
        },
    )
    decentralized_bound_work_limit: int = field(
        default=1,
        metadata={
            "doc": "BG solutions of FB-HSVI (decpomdp.planning.occupancy.search) for the decentralized "
            "upper bound per problem (0: skip the row); 1 gives its initial bound at b0, the "
            "heuristic's (Q_BG, or one Bellman step on the centralized bound); bound_time_limit "
            "is its safety stop"
        },
    )
    mbdp_max_trees: int = field(
        default=5,
        metadata={
            "doc": "trees per agent and stage of the MBDP planner in the planner row "
            "(0: no MBDP)"
        },
    )
    record_curves: bool = field(
        default=True, metadata={"doc": "record the reward of every learning step (learning curves)"}
    )

    def __post_init__(self) -> None:
        from decpomdp.errors import ConfigError

        for name in ("trials", "test_steps"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.steps < 0:
            raise ConfigError(f"steps must be >= 0, got {self.steps}")
        if not 0.0 <= self.discount < 1.0:
            raise ConfigError(f"discount must be in [0, 1), got {self.discount}")
        try:
            sizes = self.sizes()
        except ValueError:
            raise ConfigError(
                f"planner_sizes must be comma-separated integers, got {self.planner_sizes!r}"
            ) from None
        if any(n < 1 for n in sizes):
            raise ConfigError(f"planner_sizes must be >= 1, got {self.planner_sizes!r}")
        if self.bound_time_limit < 0:
            raise ConfigError(f"bound_time_limit must be >= 0, got {self.bound_time_limit}")
        if not self.planner_time_limit > 0:
            raise ConfigError(f"planner_time_limit must be > 0, got {self.planner_time_limit}")
        if self.decentralized_bound_work_limit < 0:
            raise ConfigError(f"decentralized_bound_work_limit must be >= 0, got "
                              f"{self.decentralized_bound_work_limit}")
        for name in ("planner_work_limit", "bound_work_limit"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.mbdp_max_trees < 0:
            raise ConfigError(f"mbdp_max_trees must be >= 0, got {self.mbdp_max_trees}")
        if self.reading not in ("trials", "one-policy"):
            raise ConfigError(f"reading must be 'trials' or 'one-policy', got {self.reading!r}")

    def sizes(self) -> tuple[int, ...]:
        """The controller sizes of :attr:`planner_sizes` (empty: no planner row)."""
        text = self.planner_sizes.replace(" ", "")
        if text in ("", "0"):
            return ()
        return tuple(int(x) for x in text.split(","))


@dataclass
class ProblemRow:
    """One problem's line of Table 1, with what the figures need."""

    problem: str
    paper: float | None
    learned: Summary
    init_only: Summary
    random: Summary
    mmdp_bound: float
    mmdp_simulated: Summary
    planner: float | None
    planner_detail: dict | None
    scores: np.ndarray
    curve: np.ndarray | None  # (n_curve_trials, steps) float32 rewards, or None
    sample_run: np.ndarray  # (test_steps,) rewards of one test run of trial 0's policy
    diagnostics: dict
    seconds: float
    pomdp_lower: float | None = None
    pomdp_upper: float | None = None
    pomdp_detail: dict | None = None
    decentralized_upper: float | None = None
    decentralized_detail: dict | None = None

    def to_dict(self) -> dict:
        """The JSON record of this row (keys of ``decpomdp reproduce --json``)."""
        return {
            "problem": self.problem,
            "paper": self.paper,
            "mean": self.learned.mean,
            "stderr": self.learned.stderr,
            "ci95": list(self.learned.ci95),
            "n": self.learned.n,
            "init_only": self.init_only.mean,
            "init_only_stderr": self.init_only.stderr,
            "random": self.random.mean,
            "random_stderr": self.random.stderr,
            "mmdp_bound": self.mmdp_bound,
            "mmdp_simulated": self.mmdp_simulated.mean,
            "mmdp_simulated_stderr": self.mmdp_simulated.stderr,
            "planner": self.planner,
            "planner_method": (self.planner_detail or {}).get("method"),
            "planner_detail": self.planner_detail,
            "pomdp_lower": self.pomdp_lower,
            "pomdp_upper": self.pomdp_upper,
            "pomdp_detail": self.pomdp_detail,
            "decentralized_upper": self.decentralized_upper,
            "decentralized_detail": self.decentralized_detail,
            "diagnostics": self.diagnostics,
            "seconds": self.seconds,
        }


@dataclass
class Reproduction:
    """Table 1: one :class:`ProblemRow` per problem, and how it was made."""

    rows: list[ProblemRow]
    config: ProtocolConfig
    learner: LearnerConfig
    seconds: float


def simulate_mmdp(model: Model, horizon: int, discount: float, runs: int, rng) -> np.ndarray:
    """Scores of the optimal fully observable (centralized) policy over ``runs`` simulated runs.

    Each run starts from ``s ~ b0`` and follows ``policy[t, s]`` of
    :func:`solve_mmdp_finite`, collecting the realized reward of each outcome.
    Returns ``(runs,)`` discounted scores; their mean estimates ``mmdp_bound``.
    """
    rng = resolve_rng(rng)
    flat = model.flatten()
    policy = solve_mmdp_finite(model, horizon, discount).policy
    reward = flat.realized_reward()
    s = simulate.sample_rows(np.broadcast_to(flat.b0, (runs, flat.n_states)), rng.random(runs))
    total = np.zeros(runs)
    for t in range(horizon):
        a = policy[t, s]
        y = simulate.sample_rows(flat.T[a, s], rng.random(runs))  # the one simulator's draw
        total += discount**t * reward[a, s, y]
        s = y
    return total


def _planner_row(model: Model, config: ProtocolConfig) -> tuple[float | None, dict | None]:
    """The best decentralized policy the planners find for the ``test_steps``-step score.

    Tried: MBDP at horizon ``test_steps`` with ``mbdp_max_trees`` trees (deterministic for
    its settings and seed), and stochastic finite-state controllers of each size in
    ``planner_sizes`` (:func:`controller_work` of ``planner_work_limit`` each, random
    restarts seeded by the run's seed, ``planner_time_limit`` seconds as a safety stop),
    each through the
    planner registry. Every value is the exact ``test_steps``-step score of the policy
    found, so the row is an achievable decentralized value: a lower bound on the best
    one. (JESP is not tried: its policy trees at horizon 50 would need ``|Z^k|^49``
    entries per agent.)
    """
    from decpomdp.planning import plan

    tried = []
    flat = model.flatten()
    common = {"discount": config.discount, "seed": config.seed}
    if config.mbdp_max_trees > 0:
        result = plan(flat, config.test_steps, "mbdp", max_trees=config.mbdp_max_trees, **common)
        tried.append({"method": "mbdp", "max_trees": int(config.mbdp_max_trees),
                      **_planner_keys(result)})
    if config.sizes() and flat.n_agents == 2:
        for n_nodes in config.sizes():
            work = controller_work(config.planner_work_limit, n_nodes, flat.n_states)
            result = plan(flat, config.test_steps, "controllers", n_nodes=n_nodes,
                          work_limit=work,
                          time_limit=config.planner_time_limit, **common)
            tried.append({"method": "controllers", "n_nodes": n_nodes,
                          "infinite_horizon_value": float(result.settings[
                              "infinite_horizon_value"]),
                          "restarts": int(result.settings["restarts"]),
                          **_planner_keys(result)})
    if not tried:
        return None, None
    best = max(tried, key=lambda r: r["score"])
    names = {"mbdp": f"MBDP ({best.get('max_trees')} trees)",
             "controllers": f"stochastic finite-state controllers ({best.get('n_nodes')} nodes)"}
    return best["score"], {"method": names[best["method"]], "best": best, "tried": tried}


def _planner_keys(result) -> dict:
    """The keys of one tried planner in ``planner_detail``: its score and budget."""
    return {"score": float(result.value), "seconds": float(result.seconds),
            "budget": result.budget, "complete": result.complete, "work": int(result.work),
            "work_unit": result.work_unit}


def _complete_rows(rows: dict) -> bool:
    """Whether no safety stop (time, memory) ended a computation behind ``rows``."""
    from decpomdp.budget import is_complete

    details = [rows.get("pomdp_detail"), rows.get("decentralized_detail")]
    details += list((rows.get("planner_detail") or {}).get("tried", []))
    return all(is_complete((d or {}).get("budget")) for d in details)


def _learn_and_test(
    model: Model,
    learner: LearnerConfig,
    config: ProtocolConfig,
    progress: bool,
    record_rewards: bool = False,
) -> tuple[LearnResult, np.ndarray, float]:
    """One cell of the protocol: learn (one trial per test run, or one policy), then test.

    Returns the learning result, the test scores and the seconds the tests took.
    """
    learn_trials = 1 if config.reading == "one-policy" else config.trials
    from decpomdp.evaluation.selection import train

    result = train(
        model,
        config=learner,
        steps=config.steps,
        trials=learn_trials,
        seed=config.seed,
        record_rewards=record_rewards,
        progress=progress,
    )
    tick = time.perf_counter()
    scores = _evaluate(model, result, config)
    return result, scores, time.perf_counter() - tick


def _evaluate(model: Model, result: LearnResult, config: ProtocolConfig) -> np.ndarray:
    from decpomdp.evaluation import evaluate

    episodes = config.trials if config.reading == "one-policy" else 1
    return np.asarray(
        evaluate(
            model, result, test_steps=config.test_steps, episodes=episodes, greedy=config.greedy
        )
    ).ravel()


def _reference_key(model: Model, **extra) -> dict:
    """What a reference row depends on: the model's content, and the settings named."""
    return {"model": model.name, "content_hash": model.content_hash(), **extra}


def reference_rows(
    model: Model,
    config: ProtocolConfig,
    learner: LearnerConfig,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
) -> dict:
    """Table 1's reference rows for ``model``, each computed once per model and settings.

    Returns a dict with ``init_only``, ``random`` and ``mmdp_simulated``
    (:class:`Summary`), ``mmdp_bound`` (float), ``pomdp_lower``, ``pomdp_upper`` and
    ``pomdp_detail`` (the centralized POMDP bound, :func:`~decpomdp.planning.relaxations.pomdp.pomdp_bound`),
    ``decentralized_upper`` and ``decentralized_detail`` (FB-HSVI's upper bound at ``b0``,
    :func:`~decpomdp.planning.occupancy.search.fbhsvi`),
    ``planner`` and ``planner_detail``.
    Each depends only on the model (its content hash), the discount, the
    protocol's seed, trials and test settings and, for the learner's untrained
    rows, the learner's settings; ``cache`` (default: the user's cache folder,
    :mod:`decpomdp._cache`) keeps them, so a second run pays only for learning.
    """
    cache = cache if cache is not None else ResultCache()
    say = say or (lambda msg: None)
    learn_trials = 1 if config.reading == "one-policy" else config.trials
    test = {
        "trials": config.trials,
        "seed": config.seed,
        "test_steps": config.test_steps,
        "discount": config.discount,
        "greedy": config.greedy,
        "reading": config.reading,
    }

    def untrained() -> dict:
        say(f"{model.name}: untrained and uniform random policies")
        # on the learner's seeds: 0 learning steps (theta = Q*/tau), and theta = 0
        init = learn(model, config=learner, steps=0, trials=learn_trials, seed=config.seed)
        uniform = learn(
            model,
            config=dataclasses.replace(learner, init="zero"),
            steps=0,
            trials=learn_trials,
            seed=config.seed,
        )
        return {
            "init_only": Summary.of(_evaluate(model, init, config)).to_dict(),
            "random": Summary.of(_evaluate(model, uniform, config)).to_dict(),
        }

    def mmdp() -> dict:
        say(f"{model.name}: MMDP bound")
        bound = solve_mmdp_finite(model, config.test_steps, config.discount).value
        mmdp_rng = np.random.SeedSequence([config.seed, 0x6D6D6470])  # "mmdp": its own stream
        scores = simulate_mmdp(model, config.test_steps, config.discount, config.trials, mmdp_rng)
        return {"mmdp_bound": bound, "mmdp_simulated": Summary.of(scores).to_dict()}

    def pomdp() -> dict:
        if config.bound_time_limit <= 0:
            return {"pomdp_lower": None, "pomdp_upper": None, "pomdp_detail": None}
        from decpomdp.planning import plan

        say(f"{model.name}: centralized POMDP bound ({config.bound_work_limit} point backups "
            f"at most)")
        bound = plan(model, config.test_steps, "bound", discount=config.discount,
                     seed=config.seed, work_limit=config.bound_work_limit,
                     time_limit=config.bound_time_limit, memory_limit=4 * 2**30)
        detail = bound.to_dict()
        return {"pomdp_lower": bound.value, "pomdp_upper": bound.upper,
                "pomdp_detail": {k: detail[k] for k in detail if k not in ("lower", "upper")}}

    def decentralized() -> dict:
        if config.decentralized_bound_work_limit <= 0 or config.bound_time_limit <= 0:
            return {"decentralized_upper": None, "decentralized_detail": None}
        from decpomdp.planning import plan

        say(f"{model.name}: decentralized upper bound (FB-HSVI, "
            f"{config.decentralized_bound_work_limit} BG solutions at most)")
        result = plan(model, config.test_steps, "fbhsvi", discount=config.discount,
                      seed=config.seed, work_limit=config.decentralized_bound_work_limit,
                      time_limit=config.bound_time_limit, memory_limit=4 * 2**30)
        return {"decentralized_upper": float(result.upper), "decentralized_detail": {
            "method": "fbhsvi", "value": float(result.value),
            "heuristic": result.settings.get("heuristic"), **_planner_keys(result)}}

    def planner() -> dict:
        if config.mbdp_max_trees or config.sizes():
            say(f"{model.name}: decentralized planners (MBDP with {config.mbdp_max_trees} trees, "
                f"controllers of sizes {config.planner_sizes or 'none'})")
        score, detail = _planner_row(model, config)
        return {"planner": score, "planner_detail": detail}

    learner_key = dataclasses.asdict(learner)
    rows = cache.get_or_compute(
        "untrained", _reference_key(model, learner=learner_key, **test), untrained
    )
    rows |= cache.get_or_compute(
        "mmdp",
        _reference_key(
            model,
            trials=config.trials,
            seed=config.seed,
            test_steps=config.test_steps,
            discount=config.discount,
        ),
        mmdp,
    )
    rows |= cache.get_or_compute(
        "pomdp-bound",
        _reference_key(
            model,
            test_steps=config.test_steps,
            discount=config.discount,
            seed=config.seed,
            work_limit=config.bound_work_limit,
        ),
        pomdp,
        _complete_rows,
    )
    rows |= cache.get_or_compute(
        "decentralized-bound",
        _reference_key(
            model,
            test_steps=config.test_steps,
            discount=config.discount,
            seed=config.seed,
            work_limit=config.decentralized_bound_work_limit,
        ),
        decentralized,
        _complete_rows,
    )
    rows |= cache.get_or_compute(
        "planners",
        _reference_key(
            model,
            seed=config.seed,
            test_steps=config.test_steps,
            discount=config.discount,
            sizes=list(config.sizes()),
            work_limit=config.planner_work_limit,
            mbdp_max_trees=config.mbdp_max_trees,
        ),
        planner,
        _complete_rows,
    )
    for name in ("init_only", "random", "mmdp_simulated"):
        rows[name] = Summary(**{k: rows[name][k] for k in ("mean", "stderr", "n")})
    return rows


def run_problem(
    problem: str | Model,
    config: ProtocolConfig = ProtocolConfig(),
    learner: LearnerConfig | None = None,
    progress: bool = False,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
) -> ProblemRow:
    """Run the SPEC 6 protocol on one problem: the learned row and every reference row.

    ``cache``: where the reference rows are kept (default: the user's cache
    folder; ``ResultCache(enabled=False)`` recomputes them). ``say``: called with
    a line naming each reference row as it is computed.
    """
    start = time.perf_counter()
    model = load(problem, discount=config.discount) if isinstance(problem, str) else problem
    model = model.with_discount(config.discount)
    learner = dataclasses.replace(learner or LearnerConfig(), discount=config.discount)
    result, scores, evaluate_seconds = _learn_and_test(
        model, learner, config, progress, record_rewards=config.record_curves
    )
    tick = time.perf_counter()
    refs = reference_rows(model, config, learner, cache, say)
    reference_seconds = time.perf_counter() - tick
    name = problem if isinstance(problem, str) else model.name
    return ProblemRow(
        problem=name,
        paper=PAPER_VALUES.get(name),
        learned=Summary.of(scores),
        init_only=refs["init_only"],
        random=refs["random"],
        mmdp_bound=refs["mmdp_bound"],
        mmdp_simulated=refs["mmdp_simulated"],
        planner=refs["planner"],
        planner_detail=refs["planner_detail"],
        pomdp_lower=refs["pomdp_lower"],
        pomdp_upper=refs["pomdp_upper"],
        pomdp_detail=refs["pomdp_detail"],
        decentralized_upper=refs["decentralized_upper"],
        decentralized_detail=refs["decentralized_detail"],
        scores=scores,
        curve=result.rewards,
        sample_run=sample_run(model, result, config),
        diagnostics={
            "wolf_wins": int(np.sum(result.wins)),
            "wolf_losses": int(np.sum(result.losses)),
            "impossible_observations": int(np.sum(result.impossible)),
            "learn_seconds": float(result.seconds),
            "evaluate_seconds": evaluate_seconds,
            "reference_seconds": reference_seconds,
        },
        seconds=time.perf_counter() - start,
    )


def sample_run(model: Model, result: LearnResult, config: ProtocolConfig) -> np.ndarray:
    """Per-step rewards ``(test_steps,)`` of the first trial's test run (the paper's Figure 3).

    A test run of ``t`` steps uses the first ``1 + t (n + 2)`` uniforms of the
    trial's testing stream (:mod:`decpomdp.evaluation.policies`), so the runs of
    length ``1 .. test_steps`` are prefixes of one run: ``r_t`` is the increment
    of the score from ``t`` to ``t + 1`` steps, divided by ``gamma^t``.
    """
    from decpomdp.evaluation import evaluate

    first = dataclasses.replace(
        result,
        trials=1,
        theta=result.theta[:1],
        theta_bar=result.theta_bar[:1],
        v=result.v[:1],
        w=result.w[:1],
        rewards=None,
        wins=result.wins[:1],
        losses=result.losses[:1],
        impossible=result.impossible[:1],
    )
    totals = [0.0] + [
        float(evaluate(model, first, test_steps=t, greedy=config.greedy)[0, 0])
        for t in range(1, config.test_steps + 1)
    ]
    return np.diff(totals) / config.discount ** np.arange(config.test_steps)


def reproduce(
    config: ProtocolConfig = ProtocolConfig(),
    learner: LearnerConfig | None = None,
    problems: Sequence[str] = ("paper-grid", "dectiger"),
    progress: bool = False,
    on_row: Callable[[ProblemRow], None] | None = None,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
) -> Reproduction:
    """Table 1 of the paper (SPEC 6) for ``problems``; ``cache``, ``say``: as in run_problem."""
    start = time.perf_counter()
    learner = learner or LearnerConfig()
    rows = []
    for name in problems:
        row = run_problem(name, config, learner, progress, cache, say)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return Reproduction(rows, config, learner, time.perf_counter() - start)


#: The ablations of ``decpomdp reproduce --ablations``: (label, LearnerConfig overrides).
ABLATIONS: tuple[tuple[str, dict], ...] = (
    ("full algorithm", {}),
    ("vanilla actor (theta += alpha delta phi)", {"actor": "vanilla"}),
    ("fixed step alpha_win", {"step_rule": "win"}),
    ("fixed step alpha_lose", {"step_rule": "lose"}),
    ("theta = 0 (no optimistic init)", {"init": "zero"}),
    ("softer optimistic init (tau = 10)", {"tau": 10.0}),
    ("joint tracking", {"tracking": "joint"}),
    ("independent tracking", {"tracking": "independent"}),
    ("paper-literal action estimates", {"action_estimate": "paper-literal"}),
    ("uniform action estimates", {"action_estimate": "uniform"}),
    ("reward-conditioned beliefs", {"reward_beliefs": True}),
)


@dataclass
class AblationRow:
    """One ablation on one problem: its score, or why it does not apply.

    ``seconds``: the time its learning and tests took (0 for a row that repeats another).
    """

    label: str
    problem: str
    overrides: dict
    summary: Summary | None
    note: str = ""
    seconds: float = 0.0

    def to_dict(self) -> dict:
        out: dict = {"label": self.label, "problem": self.problem, "overrides": self.overrides}
        out.update(self.summary.to_dict() if self.summary else {"mean": None})
        out["note"] = self.note
        out["seconds"] = self.seconds
        return out


def _resolved(model: Model, learner: LearnerConfig) -> LearnerConfig:
    """``learner`` with ``tracking="auto"`` made the model's kind: one learner, one config."""
    from decpomdp.learning.arrays import resolve_tracking

    return dataclasses.replace(learner, tracking=resolve_tracking(model, learner))


def run_ablations(
    config: ProtocolConfig = ProtocolConfig(),
    learner: LearnerConfig | None = None,
    problems: Sequence[str] = ("paper-grid", "dectiger"),
    progress: bool = False,
    reuse: Mapping[str, np.ndarray] | None = None,
    on_row: Callable[[AblationRow], None] | None = None,
) -> list[AblationRow]:
    """Each ablation of :data:`ABLATIONS` on each problem, all on the same seeds.

    Each is run as the protocol runs Table 1's learned row (:func:`run_problem`,
    the same reading). Ablations that come to the same learner on a problem (with
    ``tracking="auto"`` resolved to the model's kind: independent tracking is the
    full algorithm on a transition-independent model, joint tracking on a flat
    one) are run once: the same seeds give the same scores, and the repeated
    row's note names the row it repeats. ``reuse`` maps a problem to the test
    scores of the full algorithm already run on the same settings (Table 1's
    learned row, :attr:`ProblemRow.scores`), so that row is not run again.
    ``on_row`` is called with each row as it is done.
    """
    from decpomdp.errors import ConfigError

    base = dataclasses.replace(learner or LearnerConfig(), discount=config.discount)
    rows = []
    for name in problems:
        model = load(name, discount=config.discount)
        # the learners run so far on this problem, their tracking resolved: what each row was
        done: dict[LearnerConfig, tuple[str, np.ndarray]] = {}
        if reuse is not None and name in reuse:
            done[_resolved(model, base)] = ("Table 1's learned row", np.asarray(reuse[name]))
        for label, overrides in ABLATIONS:
            try:
                cfg = _resolved(model, dataclasses.replace(base, **overrides))
            except ConfigError as error:  # e.g. independent tracking on a flat model
                row = AblationRow(label, name, overrides, None, f"n/a: {error}")
            else:
                if cfg in done:
                    source, scores = done[cfg]
                    row = AblationRow(label, name, overrides, Summary.of(scores),
                                      f"the same learner as {source}: not run again")
                else:
                    start = time.perf_counter()
                    scores = _learn_and_test(model, cfg, config, progress)[1]
                    done[cfg] = (f"{label!r}", scores)
                    row = AblationRow(label, name, overrides, Summary.of(scores),
                                      seconds=time.perf_counter() - start)
            rows.append(row)
            if on_row is not None:
                on_row(row)
    return rows
