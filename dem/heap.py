"""The long-lived heap of a run, kept out of Python's cyclic garbage collector.

A packed scene is tens of thousands of long-lived Python objects (pymunk bodies, shapes,
constraints, their attribute dicts and vectors). The cyclic collector's older generations
walk every one of them each time they run, and the step loop allocates enough small
containers (pymunk's vectors, the loop's per-step records) to trigger them often: on a packed
box of 3 400 segments that walk cost about a sixth of the run's CPU time. ``gc.freeze()``
moves every object alive at that moment into a permanent generation the collector does not
walk, so the loop pays only for what it allocates itself.

What is frozen is never collected while frozen; a run that replaces its scene (a checkpoint's
restored copy) calls :func:`refreeze`, which thaws, collects the old scene's cycles once and
freezes the new heap. Leaving :func:`frozen_heap` thaws everything, so a process that runs
many runs (a sweep worker) frees each run's scene. The collector never changes a float: the
trajectory is the same with or without it.
"""

from __future__ import annotations

import contextlib
import gc

_depth = 0  # how many frozen_heap blocks are open (refreeze acts only inside one)


def refreeze() -> None:
    """Inside :func:`frozen_heap`: thaw, collect (the cycles of whatever was replaced) and
    freeze the live heap again. Outside one it does nothing (nothing is frozen to renew)."""
    if _depth > 0:
        gc.unfreeze()
        gc.collect()
        gc.freeze()


@contextlib.contextmanager
def frozen_heap():
    """Freeze the objects alive on entry (after one full collection, ~0.1 s on a packed
    box: worth it for a block of many steps); thaw them when the outermost block ends."""
    global _depth
    if _depth == 0:
        gc.collect()
        gc.freeze()
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            gc.unfreeze()


__all__ = ["frozen_heap", "refreeze"]
