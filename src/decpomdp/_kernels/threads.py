"""How the learner's kernels are compiled and run on several threads.

The kernels loop over trials (or test runs) with a plain ``range(lo, hi)``,
compiled ``nogil``; :func:`run_chunks` splits the range into contiguous
chunks and runs them on a pool of Python threads, as many as
``numba.get_num_threads()`` (so ``numba.set_num_threads`` and
``NUMBA_NUM_THREADS`` still decide). Each trial is computed by one thread from
its own inputs, so the numbers do not depend on the number of threads.

Why not ``parallel=True`` and ``prange``: for these kernels (some thousand
lines once every helper is inlined) Numba's parfor passes, which type and
lower the loop's body a second time, made up over two thirds of the compile
time (``learn_block`` 183 s of CPU cold with ``prange``, 49 s without, on the
2-core CI machine). What the parfor passes did that the kernels need is the
copy propagation that removes the variables ``inline="always"`` binds to
each helper's array arguments: without it every inlined call increments and
decrements the reference count of each array it is given (an atomic
operation), and those made up a quarter of the run time. :class:`Pipeline`
is Numba's nopython pipeline with a pass that removes those copies
(:class:`CopyPropagation`) added after type inference and rewrites.

The factored learner's kernels (:mod:`decpomdp._kernels.factored`) run on
:func:`run_chunks` too; they call helpers that are not inlined, so they keep
Numba's own pipeline.

Switch: ``DECPOMDP_NO_COPY_PROPAGATION=1`` (any value but empty or ``0``), set
before :mod:`decpomdp` is imported, compiles the kernels without
:class:`CopyPropagation`: the same numbers, bit for bit (tested), only slower.
It is there to tell whether a fault or a timing is the pass's.

Cache: Numba keys a cached kernel on its own source file and Numba's version,
not on the pipeline that compiled it, so a change to :class:`CopyPropagation`
alone would leave the kernels cached with the old pass in use. The name of
each cached kernel of this package carries :func:`cache_tag` (``cp`` and
:data:`PASS_VERSION`, or ``nocp`` with the switch on; :class:`_PassCacheLocator`):
bump :data:`PASS_VERSION` whenever the pass or :class:`Pipeline` changes, and
those kernels compile again. The kernels compiled with and without the pass
are cached side by side. (With ``NUMBA_CACHE_LOCATOR_CLASSES`` set, Numba's
list of locators replaces this package's and the tag is not there.)

Numba is bounded above in ``pyproject.toml`` because the pass reads the shape
of Numba's IR: a release that changes it could leave the pass doing nothing
(a quarter slower, nothing fails). ``tests/kernels/test_threads.py`` checks
that it still removes copies; raise the bound when it passes on the newer Numba.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
from numba.core import caching, ir, ir_utils, types
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.typed_passes import NopythonRewrites

__all__ = ["COPY_PROPAGATION", "METADATA_KEY", "NO_COPY_PROPAGATION", "PASS_VERSION",
           "Pipeline", "cache_tag", "run_chunks"]

#: Chunks per thread: enough that a thread slowed by a busy machine does not hold up the rest.
CHUNKS_PER_THREAD = 4

#: Version of :class:`CopyPropagation` and :class:`Pipeline`, in the name of every cached kernel
#: of this package (:func:`cache_tag`): bump it whenever either changes what a kernel compiles to.
PASS_VERSION = 1

#: The environment variable that turns :class:`CopyPropagation` off (any value but "" or "0").
NO_COPY_PROPAGATION = "DECPOMDP_NO_COPY_PROPAGATION"

#: Whether :class:`Pipeline` runs :class:`CopyPropagation`. Read once, at import: a kernel
#: compiled later and the cache name given to it at definition must agree.
COPY_PROPAGATION = os.environ.get(NO_COPY_PROPAGATION, "") in ("", "0")

#: Where :class:`CopyPropagation` records what it removed, in the metadata of each overload it
#: compiled (``dispatcher.overloads[sig].metadata``; not kept by Numba's cache):
#: ``{"copies": copies dropped, "field_reads": tuple field reads replaced by the hoisted one}``.
METADATA_KEY = "decpomdp_copy_propagation"


def _rename(func_ir: Any, rename: dict[str, str]) -> None:
    """Read ``rename[x]`` wherever ``x`` is read, and rebuild the definitions table."""
    ir_utils.replace_var_names(func_ir.blocks, rename)
    func_ir._definitions = ir_utils.build_definitions(func_ir.blocks)


def _used(stmt: Any) -> list[Any]:
    """The variables a statement reads (an assignment's target is not read)."""
    if isinstance(stmt, ir.Assign):
        value = stmt.value
        if isinstance(value, ir.Var):
            return [value]
        return value.list_vars() if hasattr(value, "list_vars") else []
    return stmt.list_vars()


@register_pass(mutates_CFG=False, analysis_only=False)
class CopyPropagation(FunctionPass):
    """Drop the copies ``x = y`` of the typed IR that can read ``y`` instead.

    These copies are what ``inline="always"`` makes of each helper's parameters
    (``param = argument``); for an array each costs a reference count increment
    and decrement per call. A copy goes if ``x`` and ``y`` are each assigned
    once, have the same type, ``y`` is not itself such a copy (chains go one
    link per round), and no use of ``x`` is reached from ``y``'s assignment
    without passing ``x = y`` again (so ``y`` still holds the value that was
    copied; :meth:`_unchanged`). Numba's own
    ``ir_utils.simplify`` (what the parfor pass runs) removes them too, but its
    dataflow analysis deep-copies its state at every iteration and took 40% of
    the compile time.
    """

    _name = "decpomdp_copy_propagation"

    def __init__(self) -> None:
        FunctionPass.__init__(self)

    def run_pass(self, state: Any) -> bool:
        copies = 0
        while removed := self._one_round(state):  # nested helpers: a round per level of inlining
            copies += removed
        hoisted, field_reads = self._hoist_fields(state)
        # the count is what tells a pass that still works from one that a change of
        # Numba's IR left finding nothing (tests/kernels/test_threads.py)
        state.metadata[METADATA_KEY] = {"copies": copies, "field_reads": field_reads}
        return bool(copies) or hoisted

    @staticmethod
    def _hoist_fields(state: Any) -> tuple[bool, int]:
        """Read each field of a tuple argument once, at the entry, instead of at every use.

        ``model.act_table`` inside a helper inlined in a loop is a ``getattr``
        per iteration, and for an array field a reference count increment and
        decrement. A tuple is immutable and an argument is assigned once, in
        the entry block (which comes before every other), so one read there,
        of each (argument, field), gives every later read's value. Returns
        whether any read moved, and how many reads went (replaced by the first).
        """
        func_ir, typemap = state.func_ir, state.typemap
        blocks = func_ir.blocks
        entry = ir_utils.compute_cfg_from_blocks(blocks).entry_point()
        defs = ir_utils.build_definitions(blocks)
        args = {name for name, values in defs.items()
                if len(values) == 1 and isinstance(values[0], ir.Arg)
                and isinstance(typemap[name], types.BaseTuple)}
        first: dict[tuple[str, str], Any] = {}
        rename: dict[str, str] = {}
        for block in blocks.values():
            kept = []
            for stmt in block.body:
                value = stmt.value if isinstance(stmt, ir.Assign) else None
                if (isinstance(value, ir.Expr) and value.op == "getattr"
                        and value.value.name in args and len(defs[stmt.target.name]) == 1):
                    key = (value.value.name, value.attr)
                    if key in first:
                        rename[stmt.target.name] = first[key].target.name
                    else:
                        first[key] = stmt
                    continue
                kept.append(stmt)
            block.body = kept
        if not first:
            return False, 0
        body = blocks[entry].body
        at = max((i + 1 for i, stmt in enumerate(body)
                  if isinstance(stmt, ir.Assign) and stmt.target.name in args), default=0)
        blocks[entry].body = body[:at] + list(first.values()) + body[at:]
        _rename(func_ir, rename)
        return True, len(rename)

    def _one_round(self, state: Any) -> int:
        """Drop the copies that can go now; returns how many went."""
        blocks = state.func_ir.blocks
        typemap = state.typemap
        defs: dict[str, list[tuple[int, int]]] = {}
        uses: dict[str, list[tuple[int, int]]] = {}
        copies: dict[str, str] = {}
        for label, block in blocks.items():
            for idx, stmt in enumerate(block.body):
                if isinstance(stmt, ir.Del):
                    raise AssertionError("CopyPropagation must run before ir.Del statements exist")
                for var in _used(stmt):
                    uses.setdefault(var.name, []).append((label, idx))
                if isinstance(stmt, ir.Assign):
                    defs.setdefault(stmt.target.name, []).append((label, idx))
                    if isinstance(stmt.value, ir.Var):
                        copies[stmt.target.name] = stmt.value.name
        candidates = {
            x: y
            for x, y in copies.items()
            if len(defs[x]) == 1 and len(defs.get(y, ())) == 1 and typemap[x] == typemap[y]
        }
        cfg = ir_utils.compute_cfg_from_blocks(blocks)
        in_loops = {label for loop in cfg.loops().values() for label in loop.body}
        rename = {
            x: y
            for x, y in candidates.items()
            if y not in candidates
            and self._unchanged(cfg, in_loops, defs[x][0], defs[y][0], uses.get(x, []))
        }
        if not rename:
            return 0
        for block in blocks.values():
            block.body = [
                stmt
                for stmt in block.body
                if not (isinstance(stmt, ir.Assign) and stmt.target.name in rename)
            ]
        _rename(state.func_ir, rename)
        return len(rename)

    @staticmethod
    def _unchanged(cfg: Any, in_loops: set[int], copy_at: tuple[int, int],
                   source_at: tuple[int, int], uses: list[tuple[int, int]]) -> bool:
        """Does every use of ``x`` read the ``y`` that ``x = y`` copied?

        ``copy_at``, ``source_at``: (block, index) of ``x = y`` and of ``y``'s one
        assignment; ``uses``: where ``x`` is read. A use reads another ``y`` only
        if it is reached from ``y``'s assignment without passing the copy again,
        which needs ``y``'s assignment to run more than once: to be in a loop.
        """
        copy_block, copy_idx = copy_at
        source_block, source_idx = source_at
        if source_block == copy_block and source_idx > copy_idx:
            return False
        if source_block not in in_loops:
            return True
        here: dict[int, list[int]] = {}
        for label, idx in uses:
            here.setdefault(label, []).append(idx)
        if source_block == copy_block:  # the copy is the next thing that runs after y's assignment
            return not any(source_idx < i < copy_idx for i in here.get(copy_block, []))
        if any(i > source_idx for i in here.get(source_block, [])):
            return False
        seen: set[int] = set()
        stack = [source_block]
        while stack:
            for succ, _ in cfg.successors(stack.pop()):
                if succ in seen:
                    continue
                seen.add(succ)
                if succ == copy_block:  # reads before the copy run again see the new y
                    if any(i < copy_idx for i in here.get(succ, [])):
                        return False
                elif succ == source_block:
                    if any(i < source_idx for i in here.get(succ, [])):
                        return False
                elif succ in here:
                    return False
                else:
                    stack.append(succ)
        return True


class Pipeline(CompilerBase):
    """Numba's nopython pipeline plus :class:`CopyPropagation` (``njit(pipeline_class=...)``).

    Without the pass where :data:`COPY_PROPAGATION` is False (``DECPOMDP_NO_COPY_PROPAGATION``).
    """

    def define_pipelines(self) -> list[Any]:
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        if COPY_PROPAGATION:
            pm.add_pass_after(CopyPropagation, NopythonRewrites)
        pm.finalize()
        return [pm]


def cache_tag() -> str:
    """The pass's version, or that it is off: what this package's cached kernels are named with."""
    return f"cp{PASS_VERSION}" if COPY_PROPAGATION else "nocp"


#: The folder whose kernels :class:`_PassCacheLocator` tags: this package's.
_PACKAGE_DIR = os.path.dirname(os.path.realpath(__file__))

#: Numba's list of cache locators, tried in order (``CacheImpl``; ``_CacheImpl`` in older Numba).
_CACHE_IMPL: Any = vars(caching).get("CacheImpl") or vars(caching)["_CacheImpl"]
_LOCATORS: list[Any] = _CACHE_IMPL._locator_classes


class _PassCacheLocator(caching._CacheLocator):
    """Numba's own cache locator for a kernel of this package, with :func:`cache_tag` in its names.

    A cached kernel's index and data files are named
    ``<module>.<function>-<disambiguator>.pyXY``, the disambiguator being the
    function's first line; this locator appends the tag to it, so a kernel
    cached by another :data:`PASS_VERSION`, or with the pass off, is not read
    (nor overwritten). Everything else (the folder, the source stamp) is that
    of the locator Numba would have used. Every cached kernel of the package
    is tagged, those compiled without :class:`Pipeline` too: they compile again
    when the version changes, which is simpler than telling them apart (the
    locator sees the Python function, not the dispatcher).
    """

    def __init__(self, inner: Any, tag: str) -> None:
        self._inner = inner
        self._tag = tag

    def __getattr__(self, name: str) -> Any:
        # Numba reads the locator's private attributes too (``_py_file`` for its warnings)
        if name.startswith("__") or name in ("_inner", "_tag"):
            raise AttributeError(name)
        return getattr(self._inner, name)

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> Any:
        return self._inner.get_source_stamp()

    def get_disambiguator(self) -> str:
        return f"{self._inner.get_disambiguator()}-{self._tag}"

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> _PassCacheLocator | None:
        if os.path.dirname(os.path.realpath(py_file)) != _PACKAGE_DIR:
            return None
        for other in _LOCATORS:
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, cache_tag())
        return None


# First in Numba's list, once (a reload of this module replaces the earlier class)
_LOCATORS[:] = [_PassCacheLocator] + [
    c for c in _LOCATORS
    if (c.__module__, c.__qualname__) != (__name__, _PassCacheLocator.__qualname__)
]


def run_chunks(kernel: Callable[..., None], total: int, *args: Any) -> None:
    """Call ``kernel(lo, hi, *args)`` over ``[0, total)`` in contiguous chunks, on threads.

    ``kernel`` is compiled ``nogil`` and writes its results into ``args``; the
    chunks are disjoint, so the threads never write the same entry.
    """
    threads = max(1, min(int(numba.get_num_threads()), total))
    if threads == 1:
        kernel(0, total, *args)
        return
    n_chunks = min(total, CHUNKS_PER_THREAD * threads)
    edges = [total * c // n_chunks for c in range(n_chunks + 1)]
    with ThreadPoolExecutor(threads, thread_name_prefix="decpomdp-kernel") as pool:
        futures = [pool.submit(kernel, edges[c], edges[c + 1], *args) for c in range(n_chunks)]
        try:
            for future in futures:
                future.result()
        except BaseException:  # an error or Ctrl-C: the chunks not yet started do not run
            for future in futures:
                future.cancel()
            raise
