"""FB-HSVI: heuristic search over occupancy states (Dibangoye, Amato, Buffet and
Charpillet, JAIR 2016).

- :mod:`~decpomdp.planning.occupancy.search`: the search (:func:`fbhsvi`) and its policy graph;
- ``_states``: occupancy states, their successor and canonical form;
- ``_bound``: the upper bound's payoffs (Q^dec heuristics, recursive payoffs);
- ``_terminal``: the two-stage game that closes the last two stages;
- ``_kernels``: the compiled best-reply kernels.
"""

from decpomdp.planning.occupancy.search import fbhsvi

__all__ = ["fbhsvi"]
