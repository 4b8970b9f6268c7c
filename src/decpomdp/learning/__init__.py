"""The natural actor-critic of Melo (ECAI 2008): config, learner, result (SPEC 4-5).

Two learners share the vocabulary ``learner(model, config, *, steps, trials, seed)``:

- :func:`learn` with a :class:`LearnerConfig`: the joint learner, for any
  :class:`~decpomdp.models.DecPOMDP` or TI model; returns a :class:`LearnResult`;
- :func:`learn_factored` with a :class:`FactoredConfig`: the factored learner of the
  paper's locality of interaction (SPEC 9), for the robot grids
  (:class:`~decpomdp.problems.RobotGrid`); returns a :class:`FactoredResult`.

:func:`decpomdp.evaluation.evaluate` tests either result again. Both learners are laid out
alike: ``config``, ``arrays`` (what both engines read), ``reference`` (the NumPy engine,
twin of the compiled kernels in :mod:`decpomdp._kernels`), ``learner`` (the driver),
``scoring`` (test runs) and ``result``; the factored learner's modules are the package
:mod:`decpomdp.learning.factored`. Below them: :mod:`~decpomdp.learning.engines` (streams,
blocks of uniforms, the reference loop) and :mod:`~decpomdp.learning.selection` (the best
of several candidates, for both learners).

Named settings of the joint learner are :data:`PRESETS` (:func:`get_preset`).

>>> import decpomdp
>>> from decpomdp.learning import LearnerConfig, learn
>>> model = decpomdp.load("paper-grid")
>>> result = learn(model, LearnerConfig(discount=0.95), steps=1_000, trials=4, seed=0)
>>> result.theta.shape  # (trials, agents, S, A), as LearnResult documents
(4, 2, 81, 16)
"""

from decpomdp.learning.config import PRESETS, LearnerConfig, Preset, get_preset
from decpomdp.learning.factored import (
    FactoredConfig,
    FactoredResult,
    evaluate_factored,
    learn_factored,
)
from decpomdp.learning.learner import learn
from decpomdp.learning.result import LearnResult, NonFiniteError
from decpomdp.learning.scoring import LearnedPolicy

__all__ = [
    "LearnerConfig",
    "learn",
    "LearnResult",
    "LearnedPolicy",
    "NonFiniteError",
    "PRESETS",
    "Preset",
    "get_preset",
    "FactoredConfig",
    "learn_factored",
    "FactoredResult",
    "evaluate_factored",
]
