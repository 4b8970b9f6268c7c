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

Maintenance: Numba's cache of a kernel is keyed on the kernel's own source
file, so a change to :class:`CopyPropagation` does not recompile cached
kernels; delete ``src/decpomdp/_kernels/__pycache__`` (or point
``NUMBA_CACHE_DIR`` at an empty folder) after changing it.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
from numba.core import ir, ir_utils, types
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.typed_passes import NopythonRewrites

__all__ = ["Pipeline", "run_chunks"]

#: Chunks per thread: enough that a thread slowed by a busy machine does not hold up the rest.
CHUNKS_PER_THREAD = 4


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
        changed = False
        while self._one_round(state):  # nested helpers: a round per level of inlining
            changed = True
        changed |= self._hoist_fields(state)
        return changed

    @staticmethod
    def _hoist_fields(state: Any) -> bool:
        """Read each field of a tuple argument once, at the entry, instead of at every use.

        ``model.act_table`` inside a helper inlined in a loop is a ``getattr``
        per iteration, and for an array field a reference count increment and
        decrement. A tuple is immutable and an argument is assigned once, in
        the entry block (which comes before every other), so one read there,
        of each (argument, field), gives every later read's value.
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
            return False
        body = blocks[entry].body
        at = max((i + 1 for i, stmt in enumerate(body)
                  if isinstance(stmt, ir.Assign) and stmt.target.name in args), default=0)
        blocks[entry].body = body[:at] + list(first.values()) + body[at:]
        _rename(func_ir, rename)
        return True

    def _one_round(self, state: Any) -> bool:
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
            return False
        for block in blocks.values():
            block.body = [
                stmt
                for stmt in block.body
                if not (isinstance(stmt, ir.Assign) and stmt.target.name in rename)
            ]
        _rename(state.func_ir, rename)
        return True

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
    """Numba's nopython pipeline plus :class:`CopyPropagation` (``njit(pipeline_class=...)``)."""

    def define_pipelines(self) -> list[Any]:
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.add_pass_after(CopyPropagation, NopythonRewrites)
        pm.finalize()
        return [pm]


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
