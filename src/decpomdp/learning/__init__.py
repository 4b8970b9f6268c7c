"""The natural actor-critic of Melo (ECAI 2008): config, learner, result (SPEC 4-5).

>>> from decpomdp.learning import LearnerConfig, learn
>>> result = learn(model, LearnerConfig(discount=0.95), steps=10_000, trials=100, seed=0)
"""

from decpomdp.learning.config import LearnerConfig
from decpomdp.learning.learner import learn
from decpomdp.learning.result import LearnResult, NonFiniteError

__all__ = ["LearnerConfig", "learn", "LearnResult", "NonFiniteError"]
