"""The planner registry (SPEC 10): method names to planners, with the options each one takes.

Every planner here is called the same way, ``planner(model, horizon, *, discount=None,
seed=0, budget=None, work_limit=None, time_limit=None, memory_limit=None,
progress=None, **options)``, and returns a :class:`~decpomdp.planning.result.PlanResult`
(the harness, :mod:`decpomdp.planning.harness`, gives each that signature);
:func:`plan` is the one verb that runs any of them by name. The CLI (``decpomdp plan``)
builds its options from :attr:`Planner.options` and loops over this table; a new planner
added here reaches the CLI, the benchmarks, the suite and
:func:`decpomdp.evaluation.evaluate` without a line of glue. What a caller needs to know
about a planner it asks the registry: its work unit (read from the planner itself), what
it claims (:attr:`Planner.proves_optima`, :attr:`Planner.bounds`,
:attr:`Planner.decentralized`) and whether it takes a problem at a criterion
(:meth:`Planner.applicable`), decided from the sizes alone.

:func:`register_planner` adds a planner of one's own to the table (one written with the
harness's :func:`~decpomdp.planning.harness.planner`), :func:`unregister_planner` takes it
out again; :mod:`decpomdp.planning.conformance` holds it to the contract every built-in
planner meets.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import math
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from decpomdp.errors import ConfigError
from decpomdp.planning.result import PlanResult

__all__ = ["Option", "Planner", "PLANNERS", "DEFAULT_METHOD", "get_planner", "plan", "OPTIONS",
           "register_planner", "unregister_planner"]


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


#: ``refuses(model, horizon, discount, options) -> reason or None`` (:meth:`Planner.applicable`).
Refusal = Callable[[Any, int, float, dict[str, Any]], str | None]


@dataclass(frozen=True)
class Planner:
    """A registered planner.

    Attributes
    ----------
    name : the method name (``decpomdp plan --method NAME``, ``PlanResult.method``).
    target : ``"module:function"``, the planner in the vocabulary's signature (imported
        when first used, so that the registry costs no import time; :attr:`function`), or
        the planner itself (:func:`register_planner`).
    summary : one line: what it computes and what its value means.
    options : its own options (beyond the vocabulary's) that the CLI offers.
    decentralized : False for the relaxations (``mmdp``, ``bound``), whose policies are
        centralized and whose values are upper bounds on decentralized play.
    infinite_horizon : True when ``horizon=None`` (the discounted infinite horizon) is allowed.
    proves_optima : True when a result that no budget stopped has ``optimal`` True: its
        value is the optimum (for a relaxation, the relaxation's).
    bounds : True when ``upper`` bounds the decentralized optimum from above (also when a
        budget stopped the run).
    refuses : why the planner cannot take a problem at a criterion, from the sizes alone
        (:meth:`applicable`); ``None``: it takes every one.
    """

    name: str
    target: str | Callable[..., PlanResult]
    summary: str
    options: tuple[Option, ...] = ()
    decentralized: bool = True
    infinite_horizon: bool = False
    proves_optima: bool = False
    bounds: bool = False
    refuses: Refusal | None = None

    @property
    def function(self) -> Callable[..., PlanResult]:
        """The planner itself."""
        if callable(self.target):
            return self.target
        module, _, attribute = self.target.partition(":")
        return getattr(importlib.import_module(module), attribute)

    @property
    def work_unit(self) -> str:
        """What its work budget counts (the planner's own, :mod:`decpomdp.planning.harness`)."""
        return str(self.function.work_unit)  # type: ignore[attr-defined]

    def applicable(self, model: Any, criterion: tuple[int, float],
                   options: dict[str, Any] | None = None) -> str | None:
        """Why the planner cannot run on ``model`` at ``criterion = (H, gamma)``, or ``None``.

        Decided from the model's sizes alone, before anything runs. ``options`` are the
        planner's own options as they would be given (``n_nodes``, ``max_trees``,
        ``max_observations``) and the caller's caps on the problem's size: ``max_tree_nodes``
        (JESP: the nodes of one policy tree, default 100 000), ``max_system`` (controllers:
        the ``N^2 |S|`` equations of one evaluation, default 4096), ``max_combinations`` and
        ``min_observations`` (MBDP: the ``K^M`` subtree choices of a backup; IMBDP only where
        an agent has that many observations).
        """
        if self.refuses is None:
            return None
        horizon, discount = criterion
        return self.refuses(model, int(horizon), float(discount), dict(options or {}))


def _big(n: int) -> str:
    return f"{n:,}" if n < 10**9 else f"about 10^{math.log10(n):.0f}"


def _jesp_refuses(model: Any, horizon: int, discount: float,
                  options: dict[str, Any]) -> str | None:
    n_obs = tuple(model.n_observations)
    nodes = max((z**horizon - 1) // (z - 1) if z > 1 else horizon for z in n_obs)
    most = int(options.get("max_tree_nodes", 100_000))
    if nodes > most:
        return (f"a policy tree of horizon {horizon} has {_big(nodes)} nodes per agent "
                f"(|Z_i| = {max(n_obs)}), over this row's max_tree_nodes {most}")
    return None


def _periodic_refuses(model: Any, horizon: int, discount: float,
                      options: dict[str, Any]) -> str | None:
    return _jesp_refuses(model, min(horizon, int(options.get("period", 8))), discount, options)


def _mbdp_refuses(model: Any, horizon: int, discount: float,
                  options: dict[str, Any]) -> str | None:
    n_obs = tuple(model.n_observations)
    if "min_observations" in options and max(n_obs) < options["min_observations"]:
        return (f"every agent has at most {max(n_obs)} observations: IMBDP's observation "
                f"pruning (M = {options.get('max_observations')}) is plain MBDP here")
    if "max_combinations" in options:
        k = int(options.get("max_trees", 5))
        z = min(max(n_obs), int(options.get("max_observations", max(n_obs))))
        if k**z > options["max_combinations"]:
            return (f"a backup chooses one of K = {k} subtrees for each of {z} observations: "
                    f"{_big(k**z)} combinations per agent and action, over this row's "
                    f"max_combinations {options['max_combinations']}")
    return None


def _controllers_refuse(model: Any, horizon: int, discount: float,
                        options: dict[str, Any]) -> str | None:
    if discount >= 1.0:
        return "controllers optimise a discounted infinite-horizon value (gamma < 1)"
    if model.n_agents != 2:
        return "the controller search is written for two agents"
    system = int(options.get("n_nodes", 2)) ** 2 * int(model.n_states)
    most = int(options.get("max_system", 4096))
    if system > most:
        return (f"one evaluation solves N^2 |S| = {system} linear equations, over this "
                f"row's max_system {most} (its cost is cubic)")
    return None


def _recursion(text: str) -> int | str:
    """``--recursion``: ``auto`` or a number of steps to go (the planner checks its range)."""
    if text == "auto":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected auto, 0 (off) or an integer >= 3, got {text!r}") from None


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
            (_HEURISTIC,),
            proves_optima=True,
            bounds=True,
        ),
        Planner(
            "fbhsvi",
            "decpomdp.planning.occupancy.search:fbhsvi",
            "optimal joint policy by heuristic search over occupancy states (FB-HSVI; proven "
            "optimal unless a budget stops it, then [value, upper] brackets the optimum)",
            (_HEURISTIC, _GAP, Option("bound_work_limit", int,
                                      "with --heuristic bound (or auto's choice of it): point "
                                      "backups of the centralized bound it starts from "
                                      "(default: to its 1e-3 gap)"),
             Option("bound_gap", float, "with --heuristic bound: the relative gap at which "
                    "the centralized bound it starts from stops (default 1e-3)"),
             Option("recursion", _recursion, "the recursive payoffs up to this many steps "
                    "to go, each a nested search with the joint history made public: auto "
                    "(default: H - 1, capped at 64 observation histories per agent in a "
                    "nested search, off with the bound heuristic), 0 (off) or K >= 3",
                    metavar="auto|K")),
            proves_optima=True,
            bounds=True,
        ),
        Planner(
            "jesp",
            "decpomdp.planning.local.jesp:jesp",
            "best Nash equilibrium over random restarts (DP-JESP); no optimality claim",
            (_RESTARTS,),
            refuses=_jesp_refuses,
        ),
        Planner(
            "periodic",
            "decpomdp.planning.local.periodic:periodic",
            "JESP policies of --period steps run one after another, every agent's memory "
            "reset on the shared clock, each planned from the state distribution its period "
            "starts in; no optimality claim",
            (Option("period", int, "periodic: steps between two memory resets (the periods' "
                    "policy-tree horizon; default 8)", metavar="K"), _RESTARTS),
            refuses=_periodic_refuses,
        ),
        Planner(
            "bruteforce",
            "decpomdp.planning.exact.bruteforce:brute_force",
            "every joint policy evaluated (tiny problems only)",
            proves_optima=True,
        ),
        Planner(
            "mbdp",
            "decpomdp.planning.mbdp.planner:mbdp",
            "memory-bounded dynamic programming (MBDP; IMBDP with --imbdp-observations)",
            (
                Option("max_trees", int, "mbdp: policy trees kept per agent per stage "
                       "(default 5)", metavar="K"),
                Option("max_observations", int, "mbdp: search only the M most likely "
                       "observations per agent (IMBDP; default all)",
                       flag="--imbdp-observations", metavar="M"),
            ),
            refuses=_mbdp_refuses,
        ),
        Planner(
            "controllers",
            "decpomdp.planning.controllers.planner:controllers",
            "stochastic finite-state controllers (infinite-horizon gradient ascent); value "
            "is their exact H-step score",
            (
                Option("n_nodes", int, "optimise N-node stochastic controllers per agent "
                       "(alone: the infinite-horizon problem)", flag="--controller-size",
                       metavar="N"),
                _RESTARTS,
                Option("iterations", int, "gradient steps per controller restart"),
            ),
            infinite_horizon=True,
            refuses=_controllers_refuse,
        ),
        Planner(
            "bound",
            "decpomdp.planning.relaxations.pomdp:pomdp_bound",
            "centralized POMDP bound [value, upper] (free communication: an upper bound on "
            "decentralized play)",
            (_GAP,),
            decentralized=False,
            proves_optima=True,
            bounds=True,
        ),
        Planner(
            "mmdp",
            "decpomdp.planning.relaxations.mmdp:finite_horizon_mmdp",
            "finite-horizon MMDP (fully observable, centralized): an upper bound",
            decentralized=False,
            proves_optima=True,
            bounds=True,
        ),
    )
}


#: The planner :func:`plan` and ``decpomdp plan`` run when no method is named: the exact
#: planner that proves the most within 10 minutes on the bundled problems (FB-HSVI with its
#: defaults: docs/planners.md, "Defaults").
DEFAULT_METHOD = "fbhsvi"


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


#: The planners the library ships: :func:`unregister_planner` leaves them in place.
_BUILT_IN = frozenset(PLANNERS)
#: A method name: what ``decpomdp plan --method``, a suite row's ``kind`` and
#: ``PlanResult.method`` can carry.
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def register_planner(
    name: str,
    planner: Callable[..., PlanResult] | str,
    *,
    summary: str,
    options: Iterable[Option] = (),
    decentralized: bool = True,
    infinite_horizon: bool = False,
    proves_optima: bool = False,
    bounds: bool = False,
    refuses: Refusal | None = None,
) -> Planner:
    """Add the planner ``planner`` to :data:`PLANNERS` as method ``name``.

    From then on :func:`plan` runs it by name, a suite file may use it as a row's kind
    (:func:`decpomdp.suite.register_kind`), and :func:`decpomdp.evaluation.evaluate`
    scores its policies, as for the built-in planners. The registration lasts as long as
    the process that made it: the ``decpomdp`` command line offers the built-in planners.

    Parameters
    ----------
    name : the method name; letters, digits, ``_``, ``-`` and ``.``, not already taken.
    planner : the planner in the vocabulary's signature, as
        :func:`decpomdp.planning.harness.planner` makes it (its ``method`` must be
        ``name``), or ``"module:function"`` naming one (imported now, to check it).
    summary : one line: what it computes and what its value means.
    options : the :class:`Option` entries of its own keyword options that tools offer
        (each must be one of the planner's options).
    decentralized, infinite_horizon, proves_optima, bounds, refuses : what it claims,
        as :class:`Planner` describes them.

    Returns
    -------
    Planner
        The entry now in :data:`PLANNERS`.

    Raises
    ------
    ConfigError
        A name that is taken or malformed, a planner not made by the harness (or named
        otherwise), an option it does not take, or an argument of the wrong type.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ConfigError(f"register_planner: name must be letters, digits, '_', '-' or '.', "
                          f"starting with a letter or digit; got {name!r}")
    if name in _BUILT_IN:
        raise ConfigError(f"register_planner: {name!r} is a built-in planner; choose another "
                          "name")
    if name in PLANNERS:
        raise ConfigError(f"register_planner: a planner named {name!r} is already registered; "
                          f"unregister_planner({name!r}) first, or choose another name")
    function = _planner_function(name, planner)
    if not isinstance(summary, str) or not summary.strip():
        raise ConfigError(f"register_planner {name!r}: summary must be a non-empty string")
    options = tuple(options)
    own = tuple(function.options)  # type: ignore[attr-defined]
    for option in options:
        if not isinstance(option, Option):
            raise ConfigError(f"register_planner {name!r}: options must be Option entries, "
                              f"got {type(option).__name__}")
        if option.name not in own:
            raise ConfigError(f"register_planner {name!r}: option {option.name!r} is not a "
                              f"keyword option of the planner (its options: "
                              f"{', '.join(own) or 'none'})")
    flags = {"decentralized": decentralized, "infinite_horizon": infinite_horizon,
             "proves_optima": proves_optima, "bounds": bounds}
    for flag, value in flags.items():
        if not isinstance(value, bool):
            raise ConfigError(f"register_planner {name!r}: {flag} must be True or False, "
                              f"got {value!r}")
    if refuses is not None and not callable(refuses):
        raise ConfigError(f"register_planner {name!r}: refuses must be None or a function "
                          "refuses(model, horizon, discount, options) -> reason or None")
    entry = Planner(name, function, summary, options, refuses=refuses, **flags)
    PLANNERS[name] = entry
    return entry


def _planner_function(name: str, planner: Any) -> Callable[..., PlanResult]:
    """``planner`` (or the function its ``"module:function"`` names), checked to be a
    planner of the vocabulary called ``name``."""
    where = f"register_planner {name!r}"
    if isinstance(planner, str):
        module, _, attribute = planner.partition(":")
        if not module or not attribute:
            raise ConfigError(f"{where}: expected a planner or 'module:function', "
                              f"got {planner!r}")
        try:
            planner = getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as error:
            raise ConfigError(f"{where}: cannot import {planner!r}: {error}") from None
    if not callable(planner):
        raise ConfigError(f"{where}: the planner must be callable, got "
                          f"{type(planner).__name__}")
    missing = [a for a in ("method", "work_unit", "options") if not hasattr(planner, a)]
    if missing:
        raise ConfigError(f"{where}: {getattr(planner, '__name__', planner)!r} has no "
                          f"{missing[0]}: write it as solve(run, **options) -> Outcome and "
                          "decorate it with decpomdp.planning.harness.planner(method, "
                          "work_unit), which gives it the vocabulary's signature")
    if planner.method != name:
        raise ConfigError(f"{where}: the planner names its results {planner.method!r} (the "
                          f"method its harness was given): register it as "
                          f"{planner.method!r}, or build it with planner({name!r}, ...)")
    params = inspect.signature(planner).parameters
    keywords = ("discount", "seed", "budget", "work_limit", "time_limit", "memory_limit",
                "progress")
    if list(params)[:2] != ["model", "horizon"] or any(
            k not in params or params[k].kind is not inspect.Parameter.KEYWORD_ONLY
            for k in keywords):
        raise ConfigError(f"{where}: its signature is not the vocabulary's "
                          f"planner(model, horizon, *, {', '.join(keywords)}, **options)")
    return planner


def unregister_planner(name: str) -> Planner:
    """Take the planner ``name`` that :func:`register_planner` added out of
    :data:`PLANNERS`, and return its entry (the built-in planners stay)."""
    if name in _BUILT_IN:
        raise ConfigError(f"unregister_planner: {name!r} is a built-in planner; only those "
                          "register_planner added can be unregistered")
    entry = get_planner(name)
    del PLANNERS[name]
    return entry


def plan(model: Any, horizon: int | None, method: str = DEFAULT_METHOD,
         **kwargs: Any) -> PlanResult:
    """Run the planner ``method`` (:data:`PLANNERS`; default :data:`DEFAULT_METHOD`) on
    ``model`` for ``horizon`` stages.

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
