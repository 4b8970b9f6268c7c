"""The kernels' compile pipeline and thread driver (:mod:`decpomdp._kernels.threads`)."""

from __future__ import annotations

import hashlib
import inspect
import os
import re
import subprocess
import sys
import textwrap
import time
from collections import namedtuple

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from numba.core import ir, types
from numba.core.caching import FunctionCache

import decpomdp
from decpomdp._kernels import features, learner, scoring, threads
from decpomdp._kernels.threads import METADATA_KEY, CopyPropagation, Pipeline, run_chunks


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


# --- the pass still removes copies (a change of Numba's IR could leave it finding none) ---

def _field(t, i):
    return t.x[i]


_field_inline = njit(inline="always")(_field)


def _copies_and_fields(a, t):
    """``_twice`` binds ``a`` to its parameter: a copy; ``t.x`` is read twice in the loop."""
    s = 0.0
    for i in range(a.shape[0]):
        s += _twice(a, i) + t.x[i] * _field_inline(t, i)
    return s


_T = namedtuple("_T", "x")
_ARGS = (np.arange(5.0), _T(np.linspace(1.0, 2.0, 5)))


@pytest.fixture
def pass_on(monkeypatch):
    """The pass on, as by default (whatever ``DECPOMDP_NO_COPY_PROPAGATION`` says here)."""
    monkeypatch.setattr(threads, "COPY_PROPAGATION", True)


def _compiled(fn, *args):
    """``fn`` compiled afresh by the project's pipeline (no cache: the pass runs), and called."""
    dispatcher = njit(pipeline_class=Pipeline)(fn)
    result = dispatcher(*args)
    (cres,) = dispatcher.overloads.values()
    return result, cres


def _refcounted_copies(cres):
    """The copies ``x = y`` of an array or tuple in the final IR (each an incref and a decref)."""
    ann = cres.type_annotation
    return [str(stmt) for block in ann.blocks.values() for stmt in block.body
            if isinstance(stmt, ir.Assign) and isinstance(stmt.value, ir.Var)
            and isinstance(ann.typemap[stmt.target.name], types.Array | types.BaseTuple)]


def test_copy_propagation_removes_the_copies_inlining_makes(pass_on):
    result, cres = _compiled(_copies_and_fields, *_ARGS)
    assert result == _copies_and_fields(*_ARGS)
    done = cres.metadata[METADATA_KEY]
    assert done["copies"] > 0 and done["field_reads"] > 0, done
    assert _refcounted_copies(cres) == []


def test_the_switch_compiles_without_the_pass_and_the_same_numbers(pass_on, monkeypatch):
    on, _ = _compiled(_copies_and_fields, *_ARGS)
    monkeypatch.setattr(threads, "COPY_PROPAGATION", False)
    off, cres_off = _compiled(_copies_and_fields, *_ARGS)
    assert METADATA_KEY not in cres_off.metadata
    assert _refcounted_copies(cres_off)  # what the pass removes is there without it
    assert np.float64(on).tobytes() == np.float64(off).tobytes()


def _learner_helpers(u, members, q, pi, p, x, supp):
    """Two of the learner's own inlined helpers, as its kernels call them."""
    ok = features._softmax(u, 0, 0, members, members.shape[1], members.shape[2], q, pi, p, True)
    return ok, features._support_row(x, supp, 0)


def test_copy_propagation_removes_the_copies_of_the_learners_helpers(pass_on, monkeypatch):
    def args():
        u = np.array([[[0.5, -1.0, 2.0, 0.0]]])
        members = np.array([[[0, 1], [2, 3]]])
        return (u, members, np.zeros((1, 2, 2)), np.zeros((1, 2)), np.zeros((1, 4)),
                np.array([0.0, 0.3, 0.0, 0.7]), np.zeros((1, 4), dtype=np.int64))

    on_args, off_args = args(), args()
    on, cres = _compiled(_learner_helpers, *on_args)
    assert cres.metadata[METADATA_KEY]["copies"] > 0
    assert _refcounted_copies(cres) == []
    monkeypatch.setattr(threads, "COPY_PROPAGATION", False)
    off, _ = _compiled(_learner_helpers, *off_args)
    assert on == off == (True, 2)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(on_args, off_args, strict=True))


_LEARN = textwrap.dedent("""
    import sys
    import numpy as np
    import decpomdp
    from decpomdp._kernels import learner, threads
    from decpomdp.learning import learn
    r = learn(decpomdp.load("dectiger", discount=0.95), steps=50, trials=2, seed=1)
    compiled = [cres.metadata for cres in learner._learn_trials.overloads.values()]
    np.savez(sys.argv[1], on=threads.COPY_PROPAGATION, tag=threads.cache_tag(),
             index=learner._learn_trials._cache._cache_file._index_name,
             compiled=len(compiled) > 0 and all(m is not None for m in compiled),
             ran=any(threads.METADATA_KEY in (m or {}) for m in compiled),
             **{f: getattr(r, f) for f in sys.argv[2:]})
""")
_FIELDS = ("theta", "theta_bar", "w", "v", "wins", "losses", "impossible")


def test_the_learner_learns_the_same_with_the_switch_on(tmp_path):
    from decpomdp.learning import learn  # here: the other tests need only the kernels

    if not threads.COPY_PROPAGATION:
        pytest.skip(f"{threads.NO_COPY_PROPAGATION} is set: this process's kernels lack the pass")
    # the run without the pass, in a process of its own (the switch is read at import) and a
    # cache of its own (neither reuses nor overwrites the kernels cached with the pass)
    env = dict(os.environ, **{threads.NO_COPY_PROPAGATION: "1",
                               "NUMBA_CACHE_DIR": str(tmp_path / "numba")})
    out = tmp_path / "off.npz"
    child = subprocess.Popen([sys.executable, "-c", _LEARN, str(out), *_FIELDS], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:  # the two compile at once
        mine = learn(decpomdp.load("dectiger", discount=0.95), steps=50, trials=2, seed=1)
        log, _ = child.communicate(timeout=900)
    finally:
        child.kill()
    assert child.returncode == 0, log
    off = np.load(out)
    assert not off["on"] and str(off["tag"]) == "nocp" and "-nocp." in str(off["index"])
    assert off["compiled"] and not off["ran"]  # compiled there, without the pass
    for field in _FIELDS:
        a, b = getattr(mine, field), off[field]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), field
    # and the real kernel here, if this process compiled it (a cold cache, as after every
    # upgrade of Numba, whose version the cache carries): the pass removed its copies
    for cres in learner._learn_trials.overloads.values():
        if cres.metadata is not None:  # None: read from the cache
            assert cres.metadata[METADATA_KEY]["copies"] > 0


# --- the kernels' cache is keyed on the pass ---

def test_the_learners_cache_names_carry_the_pass_version(monkeypatch):
    for kernel in (learner._learn_trials, scoring._evaluate_runs):
        assert f"-{threads.cache_tag()}.py" in kernel._cache._cache_file._index_name

    def index(py_func):
        return FunctionCache(py_func)._cache_file._index_name

    monkeypatch.setattr(threads, "COPY_PROPAGATION", True)
    now = index(learner._learn_trials.py_func)
    assert f"-cp{threads.PASS_VERSION}.py" in now
    monkeypatch.setattr(threads, "PASS_VERSION", threads.PASS_VERSION + 1)
    bumped = index(learner._learn_trials.py_func)
    monkeypatch.setattr(threads, "COPY_PROPAGATION", False)
    off = index(learner._learn_trials.py_func)
    assert len({now, bumped, off}) == 3
    assert f"-cp{threads.PASS_VERSION}.py" in bumped and "-nocp.py" in off
    assert "-cp" not in index(_doubled_sum) and "-nocp" not in index(_doubled_sum)  # not ours


def _doubled_sum(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += _twice(a, i)
    return s


def test_a_kernel_cached_by_another_pass_version_is_compiled_again(tmp_path, monkeypatch, pass_on):
    # the kernels of this test's folder named as the package's are, and cached in tmp_path
    monkeypatch.setattr(threads, "_PACKAGE_DIR", os.path.dirname(os.path.realpath(__file__)))
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    a = np.arange(4.0)

    def hits():
        kernel = njit(cache=True, pipeline_class=Pipeline)(_doubled_sum)
        assert kernel(a) == 12.0
        return sum(kernel.stats.cache_hits.values())

    assert hits() == 0
    assert hits() == 1  # the same version reads the cache
    monkeypatch.setattr(threads, "PASS_VERSION", threads.PASS_VERSION + 1)
    assert hits() == 0
    monkeypatch.setattr(threads, "COPY_PROPAGATION", False)
    assert hits() == 0
    assert hits() == 1
    version = threads.PASS_VERSION
    tags = sorted(re.search(r"-(cp\d+|nocp)\.py", path.name)[1] for path in tmp_path.rglob("*.nbi"))
    assert tags == [f"cp{version - 1}", f"cp{version}", "nocp"]  # side by side


#: (PASS_VERSION, the pass's source hash): a change to the pass must come with a new pair.
_PASS_SOURCE = (1, "a8f91162f7c7b816")


def test_pass_version_changes_with_the_pass():
    source = "".join(inspect.getsource(part) for part in
                     (threads._rename, threads._used, CopyPropagation, Pipeline))
    now = (threads.PASS_VERSION, hashlib.sha256(source.encode()).hexdigest()[:16])
    assert now == _PASS_SOURCE, (
        "CopyPropagation or Pipeline changed: if what they compile changed, bump PASS_VERSION "
        "(kernels cached with the old pass would be read otherwise); then write the new pair "
        f"in _PASS_SOURCE: {now}")
