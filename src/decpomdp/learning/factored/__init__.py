"""The factored learner (SPEC 9): locality of interaction, each agent's cost independent of ``n``.

F. S. Melo, "Exploiting locality of interactions using a policy-gradient
approach in multiagent learning", ECAI 2008, sections 3.2 and 5 (issue 12).
For TI models whose reward is a sum of local terms ``r_k(x^k, a^k, y^k)`` and
pairwise terms ``r_kj(y^k, y^j)`` (:class:`~decpomdp.problems.RobotGrid`).
Agent ``k`` keeps its own marginal ``b^k`` and the marginals ``b^j`` of the
robots it may ever meet, its candidates ``C_k`` (robots whose tiles share a
cell with its own: at most 5, whatever ``n``; the others can enter neither its
observation nor its reward, so it never tracks them). At each step ``t``:

1. ``N_k(b) = {j in C_k : reach(b^k) ∩ reach(b^j) ≠ ∅}`` (the robots whose marginals can
   meet ``k``'s within the next step; ``reach(b)``: the cells one move can lead to
   from ``supp b``); ``u_k(c) = Σ_x b^k(x) θ_k[x, c] + Σ_{j ∈ N_k} Σ_{x, x'} b^k(x)
   b^j(x') θ_kj[x, x', c]``; ``π_k(b, .) = softmax(u_k)``; sample ``a^k_t``        (SPEC 9)
2. the environment moves each robot with its local model and returns the shared
   reward ``r_t = Σ_k r_k + Σ_{k<j} r_kj`` and each robot its own observation
3. belief update (SPEC 5, independent tracking): predict ``b^k`` with ``P^k[a^k_t]``
   and each candidate with ``P^j[a_hat^j]``, ``a_hat^j = argmax_c Σ_x b^j(x) Q*_j[x, c]``
   (the others act optimally for their own single-agent MDP; option: uniform), apply
   the observation to their product and project back onto the marginals, in closed
   form (:func:`observe`): ``O(|C_k| · 9)`` work, never a joint state
4. compatible features ``φ = ∂ log π_k(b, a^k_t) / ∂θ``: ``b^k ⊗ (e_a - π)`` for ``θ_k``,
   ``b^k ⊗ b^j ⊗ (e_a - π)`` for ``θ_kj``, ``j ∈ N_k(b)``, 0 for the other pairs  (eq. 7)
5. critic on ``ξ(b) = (b^k, b^k ⊗ b^j for j ∈ N_k(b))``: ``δ = r_t + γ ξ(b')·v - ξ(b)·v``;
   ``v += β δ ξ(b)``; ``w += β (δ - φ·w) φ``                                       (3.4)
6. WoLF: ``A_hat(b, c) = φ_c · w = ω(c) - Σ_c' π(c') ω(c')`` with ``ω`` the scores of
   ``w``; winning iff ``Σ_c (π - π_bar)(c) A_hat(b, c) > 0``                          (3.3)
7. ``θ += α w`` (natural gradient); ``θ_bar += (θ - θ_bar) / (t + 1)``

Initialisation: ``θ_k = Q*_k / τ`` from robot ``k``'s single-agent MDP on its local
rewards ("a fully observable, single agent model", the abstract); ``θ_kj[x, x', c] =
E[r_kj(y, y')] / τ`` for ``y ~ P^k[c, x]``, ``y' ~ P^j[π*_j(x'), x']`` (the expected
interaction reward of ``c`` against the other's single-agent policy), or 0
(``pair_init="zero"``); ``v = w = 0``; marginals at ``b0``.

Per agent and step the work is ``O(|C_k| · 9^2 · 4)`` for tracking and the
parameters of the candidates, independent of ``n``.

Randomness (as the joint learner's, docs/learner.md): trial ``i`` has
``SeedSequence(seed, spawn_key=(i,))``, child 0 learns, child 1 tests. A
stream gives ``n`` uniforms for the start (each robot's start from its ``b0``
marginal), then ``2n`` per step: the agents' actions in agent order, then each
robot's next local state (observations are deterministic). Both engines read
the same uniforms.

The package mirrors the joint learner's: :mod:`~decpomdp.learning.factored.config`
(:class:`FactoredConfig`), :mod:`~decpomdp.learning.factored.arrays` (what both engines
read), :mod:`~decpomdp.learning.factored.reference` (the NumPy engine; its compiled twin is
:mod:`decpomdp._kernels.factored`), :mod:`~decpomdp.learning.factored.learner`
(:func:`learn_factored`), :mod:`~decpomdp.learning.factored.scoring` (test runs, the
bound) and :mod:`~decpomdp.learning.factored.result` (:class:`FactoredResult`, which
:func:`decpomdp.evaluation.evaluate` scores as it scores a joint learner's result).
Selection among candidates is the joint learner's (:mod:`decpomdp.learning.selection`).
"""

from decpomdp.learning.factored.arrays import FactoredArrays, prepare_factored
from decpomdp.learning.factored.config import FactoredConfig
from decpomdp.learning.factored.learner import learn_factored
from decpomdp.learning.factored.reference import (
    learning_step,
    neighbour_mask,
    new_trial,
    observe,
    predict,
    scores,
)
from decpomdp.learning.factored.result import FactoredResult
from decpomdp.learning.factored.scoring import evaluate_factored, run_scores, upper_bound

__all__ = [
    "FactoredConfig",
    "FactoredArrays",
    "FactoredResult",
    "prepare_factored",
    "learn_factored",
    "evaluate_factored",
    "run_scores",
    "neighbour_mask",
    "scores",
    "predict",
    "observe",
    "new_trial",
    "learning_step",
    "upper_bound",
]
