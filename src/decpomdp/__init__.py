"""decpomdp: cooperative multi-agent decision making under partial observability.

Load a model, learn with the natural actor-critic of Melo (ECAI 2008), plan,
evaluate and compare. ``decpomdp.load("paper-grid")`` and ``decpomdp.load("dectiger")``
give the paper's two problems; see ``decpomdp.problems.available()`` for the rest.
"""

from decpomdp._version import __version__
from decpomdp.errors import ConfigError, DecPOMDPError, ModelError, ParseError, ProblemNotFound
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.problems import available, load

__all__ = [
    "DecPOMDP",
    "TIDecPOMDP",
    "load",
    "available",
    "DecPOMDPError",
    "ModelError",
    "ParseError",
    "ProblemNotFound",
    "ConfigError",
    "__version__",
]
