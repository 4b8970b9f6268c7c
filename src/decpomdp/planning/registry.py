"""The planner registry (SPEC 10): method names to planners, with the options each one takes.

Every planner here is called the same way, ``planner(model, horizon, *, discount=None,
seed=0, budget=None, work_limit=None, time_limit=None, memory_limit=None,
progress=None, **options)``, and returns a :class:`~decpomdp.planning.result.PlanResult`;
:func:`plan` is the one verb that runs any of them by name. The CLI (``decpomdp plan``)
builds its options from :attr:`Planner.options` and loops over this table; a new planner
added here reaches the CLI, the benchmarks and :func:`decpomdp.evaluation.evaluate`
without a line of glue.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from decpomdp.errors import ConfigError
from decpomdp.planning.result import PlanResult

__all__ = ["Option", "Planner", "PLANNERS", "get_planner", "plan", "OPTIONS"]


@dataclass(frozen=True)
class Option:
    """One of a planner's own options, as the CLI offers it.

    Attributes
    ----------
    name : the planner's keyword argument.
    type : converts the command-line text (``int``, ``float``, ``str``).
    help : one line for ``--help``.
    flag : the command-line flag (default ``--name`` with dashes).
    choices : the allowed values, if few.
    metavar : the placeholder shown in ``--help``.
    """

    name: str
    type: Callable[[str], Any]
    help: str
    flag: str = ""
    choices: tuple[Any, ...] = ()
    metavar: str | None = None

    @property
    def cli_flag(self) -> str:
        """``flag``, or ``--`` and ``name`` with dashes."""
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments that holds the option."""
        return self.cli_flag.lstrip("-").replace("-", "_")


@dataclass(frozen=True)
class Planner:
    """A registered planner.

    Attributes
    ----------
    name : the method name (``decpomdp plan --method NAME``, ``PlanResult.method``).
    target : ``"module:function"``, the planner in the vocabulary's signature (imported
        when first used, so that the registry costs no import time; :attr:`function`).
    summary : one line: what it computes and what its value means.
    work_unit : what its work budget counts.
    options : its own options (beyond the vocabulary's).
    decentralized : False for the relaxations (``mmdp``, ``bound``), whose policies are
        centralized and whose values are upper bounds on decentralized play.
    infinite_horizon : True when ``horizon=None`` (the discounted infinite horizon) is allowed.
    """

    name: str
    target: str
    summary: str
    work_unit: str
    options: tuple[Option, ...] = ()
    decentralized: bool = True
    infinite_horizon: bool = False

    @property
    def function(self) -> Callable[..., PlanResult]:
        """The planner itself."""
        module, _, attribute = self.target.partition(":")
        return getattr(importlib.import_module(module), attribute)


_RESTARTS = Option("restarts", int, "random restarts")
# shared by the exact planner and FB-HSVI (a flag two planners share means the same)
_HEURISTIC = Option("heuristic", str, "heuristic Q of GMAA* and FB-HSVI's initial upper bound "
                    "(default auto; bound: the centralized POMDP bound's, fbhsvi only)",
                    choices=("auto", "qbg", "qpomdp", "qmdp", "bound"))
_GAP = Option("gap", float, "stop at this relative gap upper - lower (bound: default 0.01; "
              "fbhsvi: default 0, proven optimal)")

PLANNERS: dict[str, Planner] = {
    p.name: p
    for p in (
        Planner(
            "exact",
            "decpomdp.planning.exact.gmaa:gmaa_ice",
            "optimal joint policy by GMAA*-ICE (proven optimal unless a budget stops it)",
            "BG solutions",
            (_HEURISTIC,),
        ),
        Planner(
            "fbhsvi",
            "decpomdp.planning.occupancy.search:fbhsvi",
            "optimal joint policy by heuristic search over occupancy states (FB-HSVI; proven "
            "optimal unless a budget stops it, then [value, upper] brackets the optimum)",
            "BG solutions",
            (_HEURISTIC, _GAP, Option("bound_work_limit", int,
                                      "with --heuristic bound (or auto's choice of it): point "
                                      "backups of the centralized bound it starts from "
                                      "(default: to its 1e-3 gap)"),
             Option("bound_gap", float, "with --heuristic bound: the relative gap at which "
                    "the centralized bound it starts from stops (default 1e-3)"),
             Option("recursion", int, "the recursive payoffs up to this many steps to go: "
                    "each a nested search with the joint history made public (default 0: off; "
                    "e.g. 7 proves Dec-Tiger h8)")),
        ),
        Planner(
            "jesp",
            "decpomdp.planning.local.jesp:jesp",
            "best Nash equilibrium over random restarts (DP-JESP); no optimality claim",
            "best responses",
            (_RESTARTS,),
        ),
        Planner(
            "bruteforce",
            "decpomdp.planning.exact.bruteforce:brute_force",
            "every joint policy evaluated (tiny problems only)",
            "evaluations",
        ),
        Planner(
            "mbdp",
            "decpomdp.planning.mbdp.planner:mbdp",
            "memory-bounded dynamic programming (MBDP; IMBDP with --imbdp-observations)",
            "belief backups",
            (
                Option("max_trees", int, "mbdp: policy trees kept per agent per stage "
                       "(default 5)", metavar="K"),
                Option("max_observations", int, "mbdp: search only the M most likely "
                       "observations per agent (IMBDP; default all)",
                       flag="--imbdp-observations", metavar="M"),
            ),
        ),
        Planner(
            "controllers",
            "decpomdp.planning.controllers.planner:controllers",
            "stochastic finite-state controllers (infinite-horizon gradient ascent); value "
            "is their exact H-step score",
            "evaluations",
            (
                Option("n_nodes", int, "optimise N-node stochastic controllers per agent "
                       "(alone: the infinite-horizon problem)", flag="--controller-size",
                       metavar="N"),
                _RESTARTS,
                Option("iterations", int, "gradient steps per controller restart"),
            ),
            infinite_horizon=True,
        ),
        Planner(
            "bound",
            "decpomdp.planning.relaxations.pomdp:pomdp_bound",
            "centralized POMDP bound [value, upper] (free communication: an upper bound on "
            "decentralized play)",
            "point backups",
            (_GAP,),
            decentralized=False,
        ),
        Planner(
            "mmdp",
            "decpomdp.planning.relaxations.mmdp:finite_horizon_mmdp",
            "finite-horizon MMDP (fully observable, centralized): an upper bound",
            "stages",
            decentralized=False,
        ),
    )
}


def _all_options() -> tuple[Option, ...]:
    seen: dict[str, Option] = {}
    for planner in PLANNERS.values():
        for option in planner.options:
            seen.setdefault(option.cli_flag, option)
    return tuple(seen.values())


#: Every planner's own options, each flag once (a flag two planners share means the same).
OPTIONS: tuple[Option, ...] = _all_options()


def get_planner(name: str) -> Planner:
    """The registered planner ``name``, or a :class:`ConfigError` listing the names."""
    try:
        return PLANNERS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"unknown planning method {name!r}; known: {', '.join(PLANNERS)}"
        ) from None


def plan(model: Any, horizon: int | None, method: str = "exact", **kwargs: Any) -> PlanResult:
    """Run the planner ``method`` (:data:`PLANNERS`) on ``model`` for ``horizon`` stages.

    ``kwargs`` are the vocabulary's (``discount``, ``seed``, ``budget``, ``work_limit``,
    ``time_limit``, ``memory_limit``, ``progress``) and the planner's own options.

    Examples
    --------
    >>> import decpomdp
    >>> from decpomdp.planning import plan
    >>> result = plan(decpomdp.load("dectiger"), 2, "exact", discount=1.0)
    >>> round(result.value, 4), result.optimal
    (-4.0, True)
    """
    return get_planner(method).function(model, horizon, **kwargs)
