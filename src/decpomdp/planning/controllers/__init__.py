"""Stochastic finite-state controllers for the discounted infinite horizon
(:mod:`~decpomdp.planning.controllers.planner`)."""

from decpomdp.planning.controllers.planner import (
    ControllerResult,
    controllers,
    optimize_controllers,
)

__all__ = ["controllers", "optimize_controllers", "ControllerResult"]
