"""The kernels' compile pipeline and thread driver (:mod:`decpomdp._kernels.threads`)."""

from __future__ import annotations

import time
from collections import namedtuple

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from decpomdp._kernels.threads import CopyPropagation, Pipeline, run_chunks


@settings(max_examples=60, deadline=None)
@given(total=st.integers(0, 50), threads=st.integers(1, 2))
def test_run_chunks_covers_every_index_once(total, threads):
    hits = np.zeros(total, dtype=np.int64)

    def kernel(lo, hi, out):
        assert 0 <= lo <= hi <= total
        out[lo:hi] += 1

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        run_chunks(kernel, total, hits)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(hits, np.ones(total, dtype=np.int64))


def test_run_chunks_raises_the_kernels_error_and_skips_the_chunks_not_started():
    ran = []

    def kernel(lo, hi):
        ran.append(lo)
        if lo == 0:
            raise ValueError("chunk at 0")
        time.sleep(0.2)  # the other chunks take long enough for the error to be seen first

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        with pytest.raises(ValueError, match="chunk at 0"):
            run_chunks(kernel, 10)
        assert ran == [0]
        if numba.config.NUMBA_NUM_THREADS >= 2:
            numba.set_num_threads(2)
            ran.clear()
            with pytest.raises(ValueError, match="chunk at 0"):
                run_chunks(kernel, 1000)
            assert 0 in ran and len(ran) < 8  # 8 chunks; the error stops those not yet started
    finally:
        numba.set_num_threads(before)


@njit(inline="always")
def _twice(a, i):
    return a[i] * 2.0


def _inlined(a, t):
    s = 0.0
    for i in range(a.shape[0]):
        s += _twice(a, i) + t.x[i]
    return s


def _copy_in_loop(n):
    """``x = y`` where ``y`` is assigned again before ``x`` is read."""
    acc = 0.0
    x = np.zeros(1)
    for i in range(n):
        y = np.full(1, float(i))
        acc += x[0]
        x = y
    return acc


def _copy_then_loop(n):
    total = 0.0
    for i in range(n):
        y = np.full(2, float(i))
        x = y
        for j in range(2):
            total += x[j] * (j + 1)
        y = np.zeros(2)  # y assigned twice: x = y must stay a copy
        total += y[0] + x[1]
    return total


@pytest.mark.parametrize("fn, args", [
    (_inlined, (np.arange(5.0), namedtuple("T", "x")(np.ones(5)))),
    (_copy_in_loop, (6,)),
    (_copy_then_loop, (5,)),
])
def test_pipeline_gives_pythons_results(fn, args):
    assert njit(pipeline_class=Pipeline)(fn)(*args) == fn(*args)


class _CFG:
    """A control flow graph of labels, as ``cfg.successors`` gives it."""

    def __init__(self, edges):
        self.edges = edges

    def successors(self, label):
        return [(s, None) for s in self.edges.get(label, [])]


# 0 -> 1 (loop head) -> 2 (body) -> 1; 1 -> 3 (after the loop)
_LOOP = _CFG({0: [1], 1: [2, 3], 2: [1]})
_unchanged = CopyPropagation._unchanged


def test_copy_of_a_value_assigned_once_per_call_is_kept_everywhere():
    # y assigned in the entry block, which no loop contains
    assert _unchanged(_LOOP, {1, 2}, (2, 0), (0, 0), [(2, 1), (3, 0)])


def test_copy_after_its_source_in_the_loop_body():
    # y = ..., x = y in block 2; uses later in block 2 and after the loop read the copied y
    assert _unchanged(_LOOP, {1, 2}, (2, 1), (2, 0), [(2, 2), (3, 0)])
    # a use between y's assignment and the copy reads the previous x
    assert not _unchanged(_LOOP, {1, 2}, (2, 2), (2, 0), [(2, 1)])


def test_copy_read_after_its_source_ran_again():
    # y assigned in block 1 (the loop head), x = y in block 2: a use in block 3 is
    # reached from y's assignment in block 1 without passing the copy
    assert not _unchanged(_LOOP, {1, 2}, (2, 0), (1, 0), [(3, 0)])
    # a use in the loop body after the copy is fine
    assert _unchanged(_LOOP, {1, 2}, (2, 0), (1, 0), [(2, 1)])
    # the copy before y's assignment in the same block reads an older y
    assert not _unchanged(_LOOP, {1, 2}, (2, 0), (2, 1), [(2, 2)])
