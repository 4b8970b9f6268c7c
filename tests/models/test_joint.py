"""Joint indexing: MADP's convention (last agent fastest), round trips."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from decpomdp.models.joint import agent_masks, component_table, joint_components, joint_index

sizes_strategy = st.lists(st.integers(1, 4), min_size=1, max_size=4)


def test_madp_convention_last_agent_fastest():
    # example.dpomdp: joint action (a^1, a^2) = a^1 * |A^2| + a^2
    assert joint_index((1, 0), (3, 2)) == 2
    assert joint_index((0, 1), (3, 2)) == 1
    assert joint_index((2, 1, 3), (3, 2, 4)) == (2 * 2 + 1) * 4 + 3
    assert joint_components(23, (3, 2, 4)) == (2, 1, 3)


@given(sizes_strategy, st.data())
def test_round_trip(sizes, data):
    j = data.draw(st.integers(0, int(np.prod(sizes)) - 1))
    assert joint_index(joint_components(j, sizes), sizes) == j


@given(sizes_strategy)
def test_component_table_matches_manual_formula(sizes):
    table = component_table(sizes)
    assert table.shape == (int(np.prod(sizes)), len(sizes))
    for j, comps in enumerate(table):
        manual = 0
        for c, n in zip(comps, sizes):
            manual = manual * n + int(c)
        assert manual == j


@given(sizes_strategy, st.data())
def test_agent_masks_partition_joint_indices(sizes, data):
    k = data.draw(st.integers(0, len(sizes) - 1))
    mask = agent_masks(sizes, k)
    assert mask.shape == (sizes[k], int(np.prod(sizes)))
    assert (mask.sum(axis=0) == 1).all()
    assert (mask.sum(axis=1) == int(np.prod(sizes)) // sizes[k]).all()
