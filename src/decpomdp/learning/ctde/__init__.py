"""The ``ctde`` learner (docs/ctde.md): decentralized window policies, a centralized critic.

Per agent ``k``, per step ``t`` (Bono et al., ECML-PKDD 2018's family; the paper's natural
actor-critic with compatible features, SPEC 4 steps 4, 5 and 7, on a new policy class):

1. ``π_k(c | m_k) = softmax_c θ_k[m_k, c]``, ``m_k`` the window of agent ``k``'s last ``K_k``
   own (action, observation) pairs; sample ``a^k_t``                    (reference.episode)
2. the environment returns the shared reward ``r_t``, each agent its ``z^k_{t+1}``;
   ``m'_k = (m_k B_k + 1 + a^k_t |Z_k| + z^k_{t+1}) mod B_k^{K_k}``     (reference.next_memory)
3. centralized critic ``V(s, m) = v_0[s] + Σ_k v_k[s, m_k]``; ``δ = r_t + γ V(s', m') -
   V(s, m)`` (no successor at an episode's last step); each active weight ``+= β δ / (n+1)``
4. ``φ = e_m ⊗ (e_{a^k_t} - π_k(·|m))``; ``w_k += β (δ - φ·w_k) φ``            (eq. 7, 3.4)
5. ``θ_k[m, :] += α w_k[m, :]`` (the natural gradient's row at the visited window)

with ``θ = 0``, ``v = w = 0``; learning runs in episodes of ``H`` steps from ``b0`` with
every window empty (``m = 0``), as the test runs start. Execution reads each agent's own
window only; the critic (the state and every window) serves training alone.

Modules: :mod:`~decpomdp.learning.ctde.config` (:class:`CtdeConfig`),
:mod:`~decpomdp.learning.ctde.arrays` (what both engines read),
:mod:`~decpomdp.learning.ctde.reference` (the NumPy engine; twin of
:mod:`decpomdp._kernels.ctde`), :mod:`~decpomdp.learning.ctde.learner` (the driver, the
result and the policy).
"""

from decpomdp.learning.ctde.config import CtdeConfig
from decpomdp.learning.ctde.learner import CtdeResult, MemoryPolicy, learn_ctde

__all__ = ["CtdeConfig", "learn_ctde", "CtdeResult", "MemoryPolicy"]
