"""dem.heap: the run's long-lived objects are out of the cyclic collector's walk while a run
steps, and nothing stays frozen (or uncollected) once it ends."""

from __future__ import annotations

import gc
import weakref

from dem.heap import frozen_heap, refreeze


class _Node:
    pass


def _cycle() -> _Node:
    a, b = _Node(), _Node()
    a.other, b.other = b, a
    return a


def test_frozen_inside_thawed_after_and_nesting_thaws_at_the_outermost():
    gc.unfreeze()
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        n = gc.get_freeze_count()
        assert n > 0
        with frozen_heap():
            assert gc.get_freeze_count() == n  # the inner block neither refreezes nor thaws
        assert gc.get_freeze_count() == n
    assert gc.get_freeze_count() == 0


def test_refreeze_collects_a_replaced_cycle_and_does_nothing_outside():
    gc.unfreeze()
    refreeze()
    assert gc.get_freeze_count() == 0  # outside a block: nothing frozen
    with frozen_heap():
        old = _cycle()  # made after the freeze: young, collectable
        gone = weakref.ref(old)
        refreeze()  # now frozen with the heap, like a scene before its checkpoint copy
        del old  # replaced: a cycle among frozen objects, which no collection would free
        gc.collect()
        assert gone() is not None
        refreeze()  # thaw, collect, freeze: the replaced scene is freed
        assert gone() is None
    assert gc.get_freeze_count() == 0
