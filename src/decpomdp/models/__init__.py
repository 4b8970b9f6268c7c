"""Dec-POMDP models: flat, transition-independent, joint indexing and validation."""

from decpomdp.models.decpomdp import DecPOMDP
from decpomdp.models.ti import TIDecPOMDP
from decpomdp.models.validation import ModelError

Model = DecPOMDP | TIDecPOMDP

__all__ = ["DecPOMDP", "TIDecPOMDP", "ModelError", "Model"]
