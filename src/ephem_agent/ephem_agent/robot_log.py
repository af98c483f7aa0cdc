"""What an agents process says in its log: its robots' start, their end, and what they refused.

These are ``[agents] ...`` lines, as ``sweep`` says ``[sweep] ...``; an
error is one ``agents: ...`` line.

``swarm`` keeps each agents process's output as ``agents<i>.log``; these
lines make that file say which robots ran there, on which domain, how far
each got, and how many messages or subtrees each refused (the reasons are in
the bag's knowledge states: ``reject`` events).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ephem_core.config import TrialSpec

__all__ = ["robot_end_line", "robots_start_line"]


def _ranges(indices: Sequence[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``0-2,5``."""
    parts: list[str] = []
    start = previous = None
    for i in sorted(indices):
        if previous is not None and i == previous + 1:
            previous = i
            continue
        if start is not None:
            parts.append(f"{start}-{previous}" if previous != start else str(start))
        start = previous = i
    if start is not None:
        parts.append(f"{start}-{previous}" if previous != start else str(start))
    return ",".join(parts)


def robots_start_line(spec: TrialSpec, indices: Sequence[int], domain: str | None) -> str:
    kinds = [spec.kinds[i] for i in indices]
    mix = ", ".join(f"{kinds.count(k)} {k}" for k in dict.fromkeys(kinds))
    return (f"[agents] starting robots {_ranges(indices)} ({len(indices)}: {mix}) of {spec.name}, "
            f"{spec.iterations} iterations, on ROS_DOMAIN_ID {domain or '0 (unset)'}")


def robot_end_line(name: str, counts: Mapping[str, int], ended: int | None) -> str:
    """One robot's end: the step the trial ended at (None: stopped before) and its counters."""
    when = f"at the end of the trial (step {ended})" if ended is not None else "before the end of the trial"
    figures = ", ".join(f"{counts.get(k, 0)} {k.replace('_', ' ')}" for k in
                        ("queries_sent", "responses_sent", "grafted", "forgotten", "evicted"))
    refused = counts.get("rejected", 0)
    said = f"{refused} refused (the reasons: its reject states in the bag)" if refused else "nothing refused"
    return f"[agents] {name} stopped {when}: {figures}; {said}"
