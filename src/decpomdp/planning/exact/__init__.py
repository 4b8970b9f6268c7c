"""Exact finite-horizon planners over policy trees: GMAA*-ICE
(:mod:`~decpomdp.planning.exact.gmaa`) and brute force
(:mod:`~decpomdp.planning.exact.bruteforce`), which checks it on tiny models."""

from decpomdp.planning.exact.bruteforce import brute_force, count_policies
from decpomdp.planning.exact.gmaa import gmaa_ice

__all__ = ["gmaa_ice", "brute_force", "count_policies"]
