"""PettingZoo / Gymnasium environments over any decpomdp model.

``parallel_env(model_or_name)`` gives a PettingZoo ``ParallelEnv`` that
simulates a :class:`~decpomdp.DecPOMDP` (or a transition-independent model,
through its ``.flatten()``): each agent acts and sees only its own
observation, and every agent receives the shared realized reward.
``aec_env(...)`` is the same environment turned into PettingZoo's
agent-by-agent (AEC) form with ``pettingzoo.utils.parallel_to_aec``.

PettingZoo and Gymnasium are an optional extra, imported only when an
environment is built::

    pip install 'decpomdp[envs]'

Conventions (also in ``docs/sweeps.md`` and :class:`DecPOMDPParallelEnv`):

- agents are ``agent_0 .. agent_{n-1}`` in the model's agent order;
  actions and observations are the agent's individual indices, as
  ``Discrete(|A^k|)`` and ``Discrete(|Z^k|)`` spaces;
- ``reset`` returns observation ``0`` for every agent with
  ``infos[agent]["observed"] = False``: a Dec-POMDP gives no observation
  before the first step (the learner starts from ``b0``), and the flag, not
  the value, says so;
- ``state()`` is the joint state index (``state_space = Discrete(|S|)``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from decpomdp.envs.parallel import DecPOMDPParallelEnv

__all__ = ["parallel_env", "aec_env", "DecPOMDPParallelEnv", "MISSING_EXTRA"]

#: What to install when PettingZoo or Gymnasium is missing.
MISSING_EXTRA = "pip install 'decpomdp[envs]'"


def _require() -> None:
    """Import PettingZoo and Gymnasium, or say which extra provides them."""
    try:
        import gymnasium  # noqa: F401
        import pettingzoo  # noqa: F401
    except ImportError as error:
        raise ImportError(
            f"decpomdp.envs needs PettingZoo and Gymnasium ({error.name} is not installed); "
            f"install them with: {MISSING_EXTRA}"
        ) from error


def parallel_env(
    model_or_name: Any,
    *,
    max_steps: int | None = None,
    discount: float | None = None,
    render_mode: str | None = None,
    grid_map: Any = None,
    draws: str = "env",
) -> DecPOMDPParallelEnv:
    """A PettingZoo ``ParallelEnv`` simulating a model.

    Parameters
    ----------
    model_or_name : a :class:`~decpomdp.DecPOMDP`, a :class:`~decpomdp.TIDecPOMDP`,
        or a name or path :func:`decpomdp.load` accepts (``"paper-grid"``, ``"dectiger"``).
    max_steps : episode length; after this many steps every agent is truncated.
        ``None`` (default): one continuing stream, as the learner sees it (the
        problems here reset themselves, so nothing ever terminates).
    discount : override the model's discount (kept as ``env.discount``; the
        environment itself hands out undiscounted rewards).
    render_mode : ``None``, ``"ansi"`` (``render()`` returns the text) or
        ``"human"`` (``render()`` prints it).
    grid_map : a :class:`~decpomdp.problems.GridMap` (or its text) to draw grid
        problems with their goals and walls; by default ``paper-grid`` uses the
        paper's map and other grid models are drawn without goals.
    draws : ``"env"`` (two uniforms per step) or ``"learner"`` (``n + 2`` per step, the
        last two used: the stream of a learning trial, see ``reset(options={"rng": ...})``).
    """
    _require()
    from decpomdp.envs.parallel import DecPOMDPParallelEnv

    return DecPOMDPParallelEnv(
        model_or_name,
        max_steps=max_steps,
        discount=discount,
        render_mode=render_mode,
        grid_map=grid_map,
        draws=draws,
    )


def aec_env(model_or_name: Any, **kwargs: Any) -> Any:
    """The same environment in PettingZoo's AEC form (``parallel_to_aec(parallel_env(...))``).

    Agents act one at a time in the AEC API; the joint step happens once the
    last agent has acted, so the dynamics are those of :func:`parallel_env`.
    """
    _require()
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(model_or_name, **kwargs))


def __getattr__(name: str) -> Any:
    # The class lives in a module that imports PettingZoo; load it on first use only.
    if name == "DecPOMDPParallelEnv":
        _require()
        from decpomdp.envs.parallel import DecPOMDPParallelEnv

        return DecPOMDPParallelEnv
    raise AttributeError(f"module 'decpomdp.envs' has no attribute {name!r}")
