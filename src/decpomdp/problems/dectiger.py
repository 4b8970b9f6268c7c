"""Dec-Tiger (Nair et al. 2003) built in code, identical to ``problems/dectiger.dpomdp``.

The bundled file is what :func:`decpomdp.load` reads; this construction is an
independent second source that the tests compare with the parser's result.
"""

from __future__ import annotations

import numpy as np

from decpomdp.models import DecPOMDP
from decpomdp.models.joint import joint_index

__all__ = ["dec_tiger"]

STATES = ("tiger-left", "tiger-right")
ACTIONS = ("listen", "open-left", "open-right")
OBSERVATIONS = ("hear-left", "hear-right")


def dec_tiger(discount: float = 1.0, b0: tuple[float, float] = (0.5, 0.5)) -> DecPOMDP:
    """Dec-Tiger: two agents, two doors, a tiger behind one (SPEC 3)."""
    LISTEN, OPEN_L, OPEN_R = 0, 1, 2
    TL, TR = 0, 1
    A, S, Z = 9, 2, 4
    ja = lambda a1, a2: joint_index((a1, a2), (3, 3))  # noqa: E731
    T = np.full((A, S, S), 0.5)
    T[ja(LISTEN, LISTEN)] = np.eye(2)
    O = np.full((A, S, Z), 0.25)
    # both listen: each hears the tiger's side with probability 0.85, independently;
    # written as the file's literals (0.85 * 0.85 is 0.7224999999999999 in floating point)
    same, mixed, wrong = 0.7225, 0.1275, 0.0225
    O[ja(LISTEN, LISTEN), TL] = (same, mixed, mixed, wrong)  # hl-hl, hl-hr, hr-hl, hr-hr
    O[ja(LISTEN, LISTEN), TR] = (wrong, mixed, mixed, same)
    R = np.zeros((A, S))
    R[ja(LISTEN, LISTEN)] = -2
    R[ja(OPEN_L, OPEN_L)] = (-50, 20)
    R[ja(OPEN_R, OPEN_R)] = (20, -50)
    R[ja(OPEN_L, OPEN_R)] = R[ja(OPEN_R, OPEN_L)] = (-100, -100)
    R[ja(OPEN_L, LISTEN)] = R[ja(LISTEN, OPEN_L)] = (-101, 9)
    R[ja(OPEN_R, LISTEN)] = R[ja(LISTEN, OPEN_R)] = (9, -101)
    return DecPOMDP(
        n_actions=(3, 3),
        n_observations=(2, 2),
        T=T,
        O=O,
        R=R,
        b0=np.asarray(b0, dtype=float),
        discount=discount,
        state_names=STATES,
        action_names=(ACTIONS, ACTIONS),
        observation_names=(OBSERVATIONS, OBSERVATIONS),
        name="dectiger",
    )
