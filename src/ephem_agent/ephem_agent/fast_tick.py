"""A lean tick for ephem's trees, with exactly py_trees' semantics.

py_trees 2.6 spends most of a tick on bookkeeping our trees do not use:
generators, debug-log strings formatted even when logging is off, and a
``list(Status)`` per behaviour. Profiling a 50-robot trial showed 80 % of
the brain's time there. :func:`tick` walks the same py_trees objects and
applies the same rules as ``Behaviour.tick``, ``Sequence.tick`` and
``Selector.tick`` (memory=False, the only kind ephem builds), leaving every
behaviour with the status, ``current_child`` and initialise/terminate calls
py_trees would have produced. tests/agent/test_fast_tick.py checks that,
node by node, against py_trees' own tick on random runs.
"""

from __future__ import annotations

from py_trees.behaviour import Behaviour
from py_trees.common import Status
from py_trees.composites import Selector, Sequence

RUNNING, SUCCESS, FAILURE, INVALID = Status.RUNNING, Status.SUCCESS, Status.FAILURE, Status.INVALID


def stop(node: Behaviour, new_status: Status) -> None:
    """``Behaviour.stop`` / ``Composite.stop`` without logging."""
    if new_status is INVALID and node.children:
        node.current_child = None
        for child in node.children:
            if child.status is not INVALID:
                stop(child, INVALID)
    node.terminate(new_status)
    node.status = new_status


def tick(node: Behaviour) -> Status:
    """Tick ``node`` once; returns its new status."""
    composite = _COMPOSITES.get(type(node))  # exact types: a subclass may tick differently
    if composite is not None:
        return composite(node)
    if node.children:
        raise TypeError(f"fast_tick supports only Selector and Sequence composites, not {type(node).__name__}")
    if node.status is not RUNNING:
        node.initialise()
    new_status = node.update()
    if new_status is not RUNNING:
        stop(node, new_status)
    node.status = new_status
    return new_status


def _selector(node: Selector) -> Status:
    children = node.children
    if node.status is not RUNNING:
        node.current_child = children[0] if children else None
        node.initialise()
    if not children:
        node.current_child = None
        stop(node, FAILURE)
        return FAILURE
    previous = node.current_child
    for index, child in enumerate(children):
        status = tick(child)
        if status is RUNNING or status is SUCCESS:
            node.current_child = child
            if previous is None or previous is not child:
                # A new winner interrupts everything of lower priority.
                for later in children[index + 1 :]:
                    if later.status is not INVALID:
                        stop(later, INVALID)
            if status is SUCCESS:
                stop(node, SUCCESS)
            else:
                node.status = RUNNING
            return status
    stop(node, FAILURE)
    node.current_child = children[-1]
    return FAILURE


def _sequence(node: Sequence) -> Status:
    children = node.children
    if node.status is not RUNNING:
        node.current_child = children[0] if children else None
        for child in children:
            if child.status is not INVALID:
                stop(child, INVALID)
        node.initialise()
    else:
        node.current_child = children[0] if children else None
    if not children:
        node.current_child = None
        stop(node, SUCCESS)
        return SUCCESS
    last = len(children) - 1
    for index, child in enumerate(children):
        status = tick(child)
        if status is not SUCCESS:
            for later in children[index + 1 :]:
                if later.status is not INVALID:
                    stop(later, INVALID)
            if status is not RUNNING:
                stop(node, status)
            else:
                node.status = RUNNING
            return status
        if index < last:
            node.current_child = children[index + 1]
    stop(node, SUCCESS)
    return SUCCESS


_COMPOSITES = {Selector: _selector, Sequence: _sequence}
