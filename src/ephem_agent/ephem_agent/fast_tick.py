"""A lean tick for ephem's trees, with exactly py_trees' semantics.

py_trees 2.6 spends most of a tick on bookkeeping our trees do not use:
generators, debug-log strings formatted even when logging is off, and a
``list(Status)`` per behaviour. Profiling a 50-robot trial showed 80 % of
the brain's time there. :func:`tick` walks the same py_trees objects and
applies the same rules as ``Behaviour.tick``, ``Sequence.tick`` and
``Selector.tick`` (memory=False, the only kind ephem builds), leaving every
behaviour with the status, ``current_child`` and initialise/terminate calls
py_trees would have produced (but for calls of py_trees' own empty
initialise and terminate, which change nothing and are skipped).
tests/agent/test_fast_tick.py checks that, node by node, against py_trees'
own tick on random runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status
from py_trees.composites import Composite, Selector, Sequence

RUNNING, SUCCESS, FAILURE, INVALID = Status.RUNNING, Status.SUCCESS, Status.FAILURE, Status.INVALID


def stop(node: Behaviour, new_status: Status) -> None:
    """``Behaviour.stop`` / ``Composite.stop`` without logging."""
    if new_status is INVALID and node.children and isinstance(node, Composite):
        node.current_child = None
        for child in node.children:
            if child.status is not INVALID:
                stop(child, INVALID)
    if _HOOKS[type(node)][1]:
        node.terminate(new_status)
    node.status = new_status


def tick(node: Behaviour) -> Status:
    """Tick ``node`` once; returns its new status."""
    return _TICKERS[type(node)](node)


class _Hooks(dict[type[Behaviour], tuple[bool, bool]]):
    """Per class: whether it overrides ``initialise``, ``terminate``.

    py_trees' own are empty (``pass``), so not calling them changes nothing;
    most of ephem's behaviours override neither, and these calls were a fifth
    of a tick.
    """

    def __missing__(self, cls: type[Behaviour]) -> tuple[bool, bool]:
        hooks = (cls.initialise is not Behaviour.initialise, cls.terminate is not Behaviour.terminate)
        self[cls] = hooks
        return hooks


# The tick function of exactly one class takes an instance of that class: its
# argument's type depends on the key, which the type of a dict cannot say.
Ticker = Callable[[Any], Status]


class _Tickers(dict[type[Behaviour], Ticker]):
    """The tick function per class: a composite's, or one for leaves of that class (made once)."""

    def __missing__(self, cls: type[Behaviour]) -> Ticker:
        ticker = _leaf_ticker(*_HOOKS[cls])
        self[cls] = ticker
        return ticker


def _leaf_ticker(initialise: bool, terminate: bool) -> Callable[[Behaviour], Status]:
    """``Behaviour.tick`` for a leaf: initialise unless RUNNING, update, stop unless RUNNING."""

    def leaf(node: Behaviour) -> Status:
        if node.children:
            raise TypeError(f"fast_tick supports only Selector and Sequence composites, not {type(node).__name__}")
        if initialise and node.status is not RUNNING:
            node.initialise()
        new_status = node.update()
        if terminate and new_status is not RUNNING:
            node.terminate(new_status)
        node.status = new_status
        return new_status

    return leaf


def _selector(node: Selector) -> Status:
    children = node.children
    if node.status is not RUNNING:
        node.current_child = children[0] if children else None
        # Selector.initialise is py_trees' empty one (_HOOKS): not called.
    if not children:
        node.current_child = None
        stop(node, FAILURE)
        return FAILURE
    previous = node.current_child
    tickers = _TICKERS
    for index, child in enumerate(children):
        status = tickers[type(child)](child)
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
        # Sequence.initialise is py_trees' empty one (_HOOKS): not called.
    else:
        node.current_child = children[0] if children else None
    if not children:
        node.current_child = None
        stop(node, SUCCESS)
        return SUCCESS
    last = len(children) - 1
    tickers = _TICKERS
    for index, child in enumerate(children):
        status = tickers[type(child)](child)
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


_HOOKS = _Hooks()
# Exact types: a subclass of Selector or Sequence may tick differently, and is refused as a leaf with children.
_TICKERS = _Tickers({Selector: _selector, Sequence: _sequence})
# Both composites leave initialise and terminate to Behaviour's empty ones, which the composite
# tickers above rely on (they never call initialise; stop() consults _HOOKS for terminate).
assert not any(_HOOKS[cls][0] for cls in (Selector, Sequence)), "py_trees composites now initialise"
