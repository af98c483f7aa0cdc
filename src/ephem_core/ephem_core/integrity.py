"""Whether a recorded trial is clean: complete (every step there) and unperturbed.

One audit serves the recorder (live, written into the bag's metadata when
it closes) and the bag reader (from the messages, for any bag, recovered
ones included), so both say the same thing about the same messages.

A trial is **complete** when ``/clock`` holds every step ``0 .. N-1`` once
(the first step and every gap are checked, not only the last step),
``/world/state`` every ``state_period``-th of them, and every robot's final
knowledge state: the last ``KnowledgeState`` a robot publishes (a robot
publishes one only when its knowledge changes; each command it sends the
world carries how many it has published, and the world's end-of-trial
announcement names each robot's count and the step of its last one; the
recorder writes each robot's final (number, step) into the bag's verdict,
``counts["final_state_numbers"]``, which the reader checks against the bag), and
every state before it (a robot numbers its states, ``KnowledgeState.seq``:
a number missing between recorded ones is a lost state, numbers below the
first recorded one states published before the recorder matched the robot's
writer, :meth:`TrialAudit.state_gaps`), and a state of every robot (each
publishes its spawn at its first step, :meth:`TrialAudit.silent_robots`), and every
knowledge message (query or response) of every robot: the world counts
each robot's from its commands' ``knowledge_sent`` and announces the totals
at the end (``counts["knowledge_published"]``). It is **perturbed**
when something outside the deterministic protocol happened: a robot the
world declared missing, a robot's barrier timeout, messages a robot or the
recorder refused as foreign, a knowledge state out of its robot's sequence or numbered
after its final one, knowledge messages beyond a robot's count, a publisher of an unexpected name, or a
process stopped before the world announced the end. A clean trial is
complete and not perturbed; the analysis leaves the others out by default.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ephem_core import knowledge_chain, state_numbers
from ephem_core.state_numbers import StateGap
from ephem_core.messages import (ROBOT_MISSING, KnowledgeQuery, KnowledgeResponse, KnowledgeState, WorldEvent,
                                 robot_index, robot_sort_key)

# Reasons of KnowledgeState "reject" events that say something foreign reached a
# robot or the lockstep left the protocol (a clean run has none of them; the
# brain's protocol rejects, "unsolicited", "duplicate", "memory full", are normal).
PERTURBING_REASONS = ("transport:", "lockstep:", "bad subtree:")
BARRIER_TIMEOUT_REASON = "lockstep: barrier timeout"
# How many reasons or robots a verdict lists by name (the rest is counted).
LISTED = 5
MAX_REASONS = 100  # refusal reasons an end-of-trial announcement may name (a bound on what is read off the wire)
MAX_ROBOTS = 100_000  # robots an end-of-trial announcement may count the states of (the same bound)


def state_order(state: KnowledgeState) -> int:
    """Grows with every knowledge event of one robot: with its step, it names one of the robot's states."""
    return (state.grafted + state.forgotten + state.evicted + state.rejected + state.duplicates
            + state.borrowed + state.released + state.overheard + state.buffer_dropped)


def trial_end_text(steps: int, command_timeouts: int, iterations: int | None = None,
                   refused_commands: Mapping[str, int] | None = None,
                   published: Sequence[tuple[int, int, int]] | None = None) -> str:
    """The world's end-of-trial announcement on ``topics.STATUS`` (JSON): the steps it ran, of ``iterations``.

    Fewer steps than iterations: the trial's stop condition ended it early. ``refused_commands``:
    the commands the world refused, by reason (a forged batch's bad code, ...). ``published``: per
    robot (by index), from its commands: the KnowledgeStates it published, the step of its last one (-1:
    none) and the knowledge messages (queries and responses) it published.
    """
    data: dict[str, Any] = {"finished": int(steps), "iterations": int(iterations if iterations is not None else steps),
                            "command_timeouts": int(command_timeouts)}
    if refused_commands:
        data["refused_commands"] = {str(reason): int(n) for reason, n in refused_commands.items()}
    if published is not None:
        data["published"] = [[int(states), int(step), int(sent)] for states, step, sent in published]
    return json.dumps(data)


def parse_trial_end(text: str, iterations: int) -> dict[str, Any] | None:
    """The announcement of the end of this trial (``iterations`` steps at most), or None for anything else."""
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        return None
    if not isinstance(data, dict):
        return None
    finished, planned = data.get("finished"), data.get("iterations", data.get("finished"))
    if not isinstance(finished, int) or planned != iterations or not 0 < finished <= iterations:
        return None
    timeouts = data.get("command_timeouts", 0)
    end: dict[str, Any] = {"finished": finished, "command_timeouts": timeouts if isinstance(timeouts, int) else 0}
    refused = data.get("refused_commands")
    if isinstance(refused, dict):
        end["refused_commands"] = {str(reason)[:200]: n for reason, n in list(refused.items())[:MAX_REASONS]
                                   if isinstance(n, int) and n > 0}
    published = data.get("published")
    if isinstance(published, list) and len(published) <= MAX_ROBOTS and all(map(_is_count, published)):
        end["published"] = [(states, step, sent) for states, step, sent in published]
    return end


def _is_count(entry: object) -> bool:
    """Whether ``entry`` is a robot's [states, step of the last, knowledge messages] as the world announces it."""
    return (isinstance(entry, list) and len(entry) == 3 and all(type(v) is int for v in entry)
            and entry[0] >= 0 and entry[1] >= -1 and entry[2] >= 0)


@dataclass
class Verdict:
    """What an audit concluded: complete, perturbed, and why (``reasons``), with counts."""

    complete: bool
    perturbed: bool
    reasons: list[str] = field(default_factory=list)
    counts: dict[str, Any] = field(default_factory=dict)
    # "authenticated" (every message checked against the trial key), "unauthenticated" (a
    # ROS trial without a key: foreign messages were caught only by the checks), "" (not known:
    # an inproc trial, a bag from before the key, or a recovered one).
    authentication: str = ""

    @property
    def clean(self) -> bool:
        return self.complete and not self.perturbed

    @property
    def status(self) -> str:
        return "clean" if self.clean else ("incomplete" if not self.complete else "perturbed")

    def to_dict(self) -> dict[str, Any]:
        out = {"status": self.status, "complete": self.complete, "perturbed": self.perturbed,
               "reasons": list(self.reasons), "counts": dict(self.counts)}
        if self.authentication:
            out["authentication"] = self.authentication
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Verdict:
        return cls(bool(data.get("complete")), bool(data.get("perturbed")), [str(r) for r in data.get("reasons", [])],
                   dict(data.get("counts", {})), str(data.get("authentication", "")))


class TrialAudit:
    """Feed it a trial's recorded messages (any order); ``verdict()`` says whether it is clean."""

    def __init__(self, iterations: int, robot_names: Iterable[str], state_period: int = 100):
        self.iterations = int(iterations)
        self.names = set(robot_names)
        self.state_period = max(1, int(state_period))
        self.clock_steps: set[int] = set()
        self.clock_repeats = 0
        self.clock_outside = 0
        self.state_steps: set[int] = set()
        self.missing: dict[int, int] = {}  # robot index -> first step declared missing
        self.missing_events = 0
        self.refused: dict[str, int] = {}  # perturbing reason -> messages
        self.last_rejected: dict[str, int] = {}
        self.foreign: dict[str, int] = {}  # what the recorder or the reader refused -> count
        self.end: dict[str, Any] | None = None  # the world's announcement, if heard
        self.world_refused: dict[str, int] = {}  # commands the world refused, by reason (from a recorded verdict)
        self.chains: dict[str, set[knowledge_chain.Entry]] = {}  # robot -> its states, as the chain check keeps them
        # robot -> (KnowledgeState.seq, step) of its final state, from the world's end (``take_end``), when known
        self.finals: dict[str, tuple[int, int]] = {}
        self.sent: dict[str, int] = {}  # robot -> the knowledge messages it published, from the world's end
        self.knowledge_seen: dict[str, set[tuple[int, int]]] = {}  # robot -> (step, seq) of its messages fed
        # robot -> the last /clock step the recorder had taken when its reader matched the robot's state
        # writer, for robots matched only once the trial was under way (a recorder the robots did not wait
        # for: ``agents`` without --wait-for-recorder). A reliable reader gets every state published after
        # the match, in order: states missing before the first recorded one were published before it.
        self.matched_late: dict[str, int] = {}
        self.numbers: dict[str, dict[int, int]] = {}  # robot -> {KnowledgeState.seq: its step} of the states fed
        self.interrupted = ""  # how the recording was stopped before the end, if it was
        self.authentication = ""  # Verdict.authentication, as the live recorder knew it

    # -------------------------------------------------------------- feeding

    def take_end(self, end: Mapping[str, Any] | None) -> None:
        """The world's end-of-trial announcement (``parse_trial_end``), with each robot's final state."""
        self.end = dict(end) if end is not None else None
        by_index = {robot_index(name): name for name in self.names}
        for i, (states, step, sent) in enumerate((end or {}).get("published", ())):
            if i in by_index:
                self.sent[by_index[i]] = sent
                if states > 0:
                    self.finals[by_index[i]] = (states - 1, step)

    def clock(self, step: int) -> None:
        if not 0 <= step < self.iterations:
            self.clock_outside += 1
        elif step in self.clock_steps:
            self.clock_repeats += 1
        else:
            self.clock_steps.add(step)

    def world_state(self, step: int) -> None:
        self.state_steps.add(step)

    def world_event(self, event: WorldEvent) -> None:
        if event.kind == ROBOT_MISSING:
            self.missing_events += 1
            self.missing.setdefault(event.robot, event.step)

    def knowledge_state(self, state: KnowledgeState) -> None:
        if state.robot not in self.names:
            self.refuse_foreign(f"knowledge state of {state.robot[:40]!r}, not a robot of this trial")
            return
        self.chains.setdefault(state.robot, set()).add(knowledge_chain.entry(state))
        self.numbers.setdefault(state.robot, {}).setdefault(state.seq, state.step)
        previous = self.last_rejected.get(state.robot, 0)
        self.last_rejected[state.robot] = max(previous, state.rejected)
        if state.event == "reject" and state.reason.startswith(PERTURBING_REASONS):
            reason = state.reason.split(" at step ")[0]  # one key per kind of reason
            self.refused[reason] = self.refused.get(reason, 0) + max(1, state.rejected - previous)

    def knowledge_message(self, message: KnowledgeQuery | KnowledgeResponse) -> None:
        """A query or response: counted by sender, once per (step, seq), against what the world counted."""
        sender = message.asker if isinstance(message, KnowledgeQuery) else message.responder
        if sender in self.names:
            self.knowledge_seen.setdefault(sender, set()).add((message.step, message.seq))

    def knowledge_owed(self) -> dict[str, int]:
        """Per robot, the knowledge messages the world counted (its commands' ``knowledge_sent``) not fed
        here. Not a robot the world declared missing (what it sent before it went is not known)."""
        out: dict[str, int] = {}
        for name, sent in sorted(self.sent.items(), key=lambda item: robot_sort_key(item[0])):
            owed = sent - len(self.knowledge_seen.get(name, ()))
            if owed > 0 and robot_index(name) not in self.missing:
                out[name] = owed
        return out

    def knowledge_beyond(self) -> dict[str, int]:
        """Per robot, recorded knowledge messages beyond those the world counted (no robot sends them)."""
        return {name: len(seen) - self.sent[name] for name, seen in sorted(self.knowledge_seen.items())
                if name in self.sent and len(seen) > self.sent[name] and robot_index(name) not in self.missing}

    def refuse_foreign(self, reason: str, count: int = 1) -> None:
        """Something the recorder (or reader) took for foreign: a message of no robot, an unknown publisher."""
        self.foreign[reason] = self.foreign.get(reason, 0) + count

    def message(self, topic: str, message: Any) -> None:
        """Any recorded message, dispatched by type (``/clock`` carries the int step)."""
        if isinstance(message, int):
            self.clock(message)
        elif isinstance(message, KnowledgeState):
            self.knowledge_state(message)
        elif isinstance(message, WorldEvent):
            self.world_event(message)
        elif isinstance(message, (KnowledgeQuery, KnowledgeResponse)):
            self.knowledge_message(message)
        elif topic.endswith("/state") and hasattr(message, "robot_pose"):
            self.world_state(message.step)

    # -------------------------------------------------------------- verdict

    def before_match(self, name: str, step: int) -> bool:
        """Whether a state of ``name`` at ``step`` can have been published before the recorder matched it."""
        return step <= self.matched_late.get(name, -1)

    def _missing_states(self, counts: dict[str, Any]) -> list[str]:
        """The reasons for knowledge states not in the recording: lost in the trial, or published
        before the recorder matched their writer (not a loss in the trial, and not a whole recording)."""
        reasons: list[str] = []
        unrecorded = sorted(name for name, final in self.finals.items() if not self.holds_final(name))
        early = [name for name in unrecorded if self.before_match(name, self.finals[name][1])]
        lost = [name for name in unrecorded if name not in early]
        for names, what, key in ((lost, "missing", "final_states_missing"),
                                 (early, "published before the recorder matched its writer",
                                  "final_states_before_match")):
            if names:
                listed = _listed([f"{name} (step {self.finals[name][1]})" for name in names])
                reasons.append(f"incomplete: final knowledge state of {len(names)} robot(s) {what}: {listed}")
                counts[key] = len(names)
        reasons += self._missing_knowledge(counts)
        silent = self.silent_robots()
        if silent:
            reasons.append(f"incomplete: no knowledge state recorded of {len(silent)} robot(s): {_listed(silent)}")
            counts["robots_without_states"] = len(silent)
        lost_states, early_states = self.state_gaps()
        for by_robot, what, key in ((lost_states, "incomplete: knowledge states missing", "state_gaps"),
                                 (early_states, "incomplete: knowledge states published before the recorder matched "
                                  "their writer", "state_gaps_before_match")):
            if by_robot:
                listed = _listed([f"{name} ({found[0].describe()})" for name, found in by_robot.items()])
                reasons.append(f"{what} for {len(by_robot)} robot(s): {listed}")
                counts[key] = {name: len(found) for name, found in by_robot.items()}
        if self.matched_late:
            counts["matched_late"] = dict(sorted(self.matched_late.items()))
        return reasons

    def holds_final(self, name: str) -> bool:
        """Whether the final state the world announced of ``name`` is among the recorded ones."""
        return name in self.finals and self.finals[name][0] in self.numbers.get(name, {})

    def after_final(self) -> dict[str, int]:
        """Per robot: its recorded states numbered after its final one (no robot makes them: foreign).

        Not a robot the world declared missing: restarted, it numbers from 0 again.
        """
        out: dict[str, int] = {}
        for name, (final, _) in sorted(self.finals.items()):
            beyond = sum(1 for seq in self.numbers.get(name, {}) if seq > final)
            if beyond and robot_index(name) not in self.missing:
                out[name] = beyond
        return out

    def _missing_knowledge(self, counts: dict[str, Any]) -> list[str]:
        """Knowledge messages the world counted and the recording lacks: of robots matched in time (lost in
        the trial), and of robots the recorder matched only once the trial was under way."""
        owed = self.knowledge_owed()
        reasons = []
        for late, whose, key in ((False, "", "knowledge_missing"),
                                 (True, " the recorder matched late", "knowledge_before_match")):
            named = {name: n for name, n in owed.items() if (name in self.matched_late) == late}
            if named:
                listed = _listed([f"{name} ({n} of {self.sent[name]})" for name, n in named.items()])
                reasons.append(f"incomplete: knowledge messages missing for {len(named)} robot(s){whose}, "
                               f"{sum(named.values())} in all: {listed}")
                counts[key] = named
        return reasons

    def silent_robots(self) -> list[str]:
        """Robots of which nothing was recorded: every robot publishes a state at its first step (its
        spawn), so a robot with no recorded state and no final state heard lost all it published. Not
        a robot the world declared missing (it may never have stepped), nor one the recorder matched
        late (what it published before the match is named apart)."""
        return sorted((name for name in self.names if name not in self.numbers and name not in self.finals
                       and name not in self.matched_late and robot_index(name) not in self.missing),
                      key=robot_sort_key)

    def state_gaps(self) -> tuple[dict[str, list[StateGap]], dict[str, list[StateGap]]]:
        """The knowledge states missing by their own numbers: (lost, published before the match)."""
        return state_numbers.by_robot(self.numbers, set(self.missing), self.matched_late)

    def gaps(self) -> list[tuple[int, int]]:
        """Missing ``/clock`` steps of 0 .. N-1 as [first, last] ranges."""
        out: list[tuple[int, int]] = []
        start = None
        for step in range(self.iterations):
            if step not in self.clock_steps:
                start = step if start is None else start
            elif start is not None:
                out.append((start, step - 1))
                start = None
        if start is not None:
            out.append((start, self.iterations - 1))
        return out

    def verdict(self, end_required: bool = False) -> Verdict:
        """``end_required``: a live recorder also needs the world's announcement of the end."""
        counts: dict[str, Any] = {}
        chains = {name: knowledge_chain.gaps(name, self.chains[name]) for name in self.chains}
        incomplete = self._incomplete(counts, end_required)
        perturbed = self._perturbed(chains, counts)
        return Verdict(not incomplete, bool(perturbed), incomplete + perturbed, counts, self.authentication)

    def _incomplete(self, counts: dict[str, Any], end_required: bool) -> list[str]:
        """The reasons the recording is not whole: steps, world states, knowledge states, the end."""
        reasons = self._steps_missing(counts)
        reasons += self._missing_states(counts)
        if self.finals:
            counts["final_state_numbers"] = {name: list(final) for name, final in sorted(self.finals.items())}
        if self.sent:
            counts["knowledge_published"] = dict(sorted(self.sent.items()))
        if end_required and self.end is None and not self.interrupted:
            reasons.append("incomplete: the world never announced the end of the trial")
        return reasons

    def _steps_missing(self, counts: dict[str, Any]) -> list[str]:
        """Steps missing on ``/clock``; world states missing, when every step is there."""
        gaps = self.gaps()
        if gaps:
            lost = sum(b - a + 1 for a, b in gaps)
            listed = _listed([f"{a}" if a == b else f"{a}-{b}" for a, b in gaps])
            counts["steps_missing"] = lost
            return [f"incomplete: {lost} of {self.iterations} steps missing on /clock ({listed})"]
        expected_states = set(range(0, self.iterations, self.state_period))
        states_missing = len(expected_states - self.state_steps)
        if states_missing:
            counts["states_missing"] = states_missing
            return [f"incomplete: {states_missing} of {len(expected_states)} world states missing"]
        return []

    def _perturbed(self, chains: Mapping[str, list[knowledge_chain.Gap]], counts: dict[str, Any]) -> list[str]:
        """The reasons the trial left the deterministic protocol, in the order a verdict lists them."""
        reasons = [f"interrupted: {self.interrupted}"] if self.interrupted else []
        reasons += self._absent(counts)
        world_refused = self._with_announced(self.world_refused, "refused_commands")
        if world_refused:
            reasons.append(_tally("commands refused by the world", world_refused, LISTED))
            counts["refused_by_world"] = dict(sorted(world_refused.items()))
        barrier = sum(n for r, n in self.refused.items() if r.startswith(BARRIER_TIMEOUT_REASON))
        if barrier:
            reasons.append(f"barrier timeouts: {barrier}")
            counts["barrier_timeouts"] = barrier
        refused = {r: n for r, n in self.refused.items() if not r.startswith(BARRIER_TIMEOUT_REASON)}
        if refused:
            reasons.append(_tally("foreign messages refused by robots", refused, LISTED))
            counts["refused_by_robots"] = dict(sorted(refused.items()))
        finding = _chain_finding(chains)
        if finding:
            reasons.append(finding[0])
            counts["states_out_of_sequence"] = finding[1]
        for what, by_robot, key in (("knowledge messages beyond those the world counted", self.knowledge_beyond(),
                                     "knowledge_beyond"),
                                    ("knowledge states numbered after the robot's final one", self.after_final(),
                                     "states_after_final")):
            if by_robot:
                listed = _listed([f"{name} ({n})" for name, n in by_robot.items()])
                reasons.append(f"{what} for {len(by_robot)} robot(s): {listed}")
                counts[key] = by_robot
        foreign = dict(self.foreign)
        if self.clock_repeats or self.clock_outside:
            foreign["/clock repeated or outside 0..N-1"] = self.clock_repeats + self.clock_outside
        if foreign:
            reasons.append(_tally("foreign messages in the recording", foreign))  # a few kinds: every one is named
            counts["foreign"] = dict(sorted(foreign.items()))
        return reasons

    def _absent(self, counts: dict[str, Any]) -> list[str]:
        """The robots the world declared missing."""
        reasons: list[str] = []
        if self.missing:
            robots = _listed([f"robot_{i} at step {s}" for i, s in sorted(self.missing.items())])
            reasons.append(f"robots missing: {len(self.missing)} ({robots})")
            counts["robots_missing"] = len(self.missing)
            counts["robot_missing_events"] = self.missing_events
        return reasons

    def _with_announced(self, known: Mapping[str, int], key: str) -> dict[str, int]:
        """``known``, joined by the entries of the world's end-of-trial announcement under ``key``."""
        out = dict(known)
        if self.end is not None:
            for name, value in dict(self.end.get(key, {})).items():
                out.setdefault(name, value)
        return out


def _tally(what: str, counted: Mapping[str, int], listed: int | None = None) -> str:
    """``what: total (reason: n; ...)``, the ``listed`` most frequent reasons named (None: all of them)."""
    top = sorted(counted.items(), key=lambda item: -item[1])[:listed]
    return f"{what}: {sum(counted.values())} (" + "; ".join(f"{r}: {n}" for r, n in top) + ")"


def _listed(items: Sequence[str]) -> str:
    """The first LISTED of ``items``, comma-separated, with ", ..." when there are more."""
    return ", ".join(items[:LISTED]) + (", ..." if len(items) > LISTED else "")


def _chain_finding(chains: Mapping[str, list[knowledge_chain.Gap]]) -> tuple[str, dict[str, int]] | None:
    """The reason naming the robots with knowledge states out of sequence, and how many each has."""
    by_robot = {name: found for name, found in sorted(chains.items()) if found}
    if not by_robot:
        return None
    listed = _listed([found[0].describe() for found in by_robot.values()])
    return (f"knowledge states out of sequence for {len(by_robot)} robot(s): {listed}",
            {name: len(found) for name, found in by_robot.items()})


def _merge_robot_steps(audit: TrialAudit, recorded: object, into: dict[str, int]) -> None:
    """A recorded ``{robot: step}`` count (as read back from JSON: checked) joined into the audit's."""
    for name, step in (recorded.items() if isinstance(recorded, dict) else ()):
        if name in audit.names and isinstance(step, int):
            into.setdefault(name, step)


def _merge_finals(audit: TrialAudit, recorded: object) -> None:
    """The recorded ``{robot: [seq, step]}`` of the robots' final states (checked) joined into the audit's."""
    for name, final in (recorded.items() if isinstance(recorded, dict) else ()):
        if (name in audit.names and isinstance(final, list) and len(final) == 2
                and all(isinstance(v, int) for v in final)):
            audit.finals.setdefault(name, (final[0], final[1]))


def _merge_counted(recorded: object, into: dict[str, int]) -> None:
    """A recorded ``{name: count}`` (as read back from JSON: checked) joined into one of the audit's."""
    for name, n in (recorded.items() if isinstance(recorded, dict) else ()):
        if isinstance(n, int):
            into.setdefault(str(name), n)


def _absorb(recorded: Verdict, audit: TrialAudit) -> None:
    """What only the live recorder saw, from its verdict, joined into the reader's audit."""
    for reason, count in dict(recorded.counts.get("foreign", {})).items():
        if reason not in audit.foreign and isinstance(count, int):
            audit.foreign[reason] = count
    _merge_finals(audit, recorded.counts.get("final_state_numbers", {}))
    _merge_robot_steps(audit, recorded.counts.get("knowledge_published", {}), audit.sent)
    _merge_robot_steps(audit, recorded.counts.get("matched_late", {}), audit.matched_late)
    _merge_counted(recorded.counts.get("refused_by_world", {}), audit.world_refused)
    for reason in recorded.reasons:
        if reason.startswith("interrupted: "):
            audit.interrupted = reason.removeprefix("interrupted: ")
    audit.authentication = recorded.authentication


def merge(recorded: Verdict | None, audit: TrialAudit) -> Verdict:
    """The reader's verdict: its audit of the messages, plus what only the live recorder saw.

    The recorder counted what it refused and never wrote (forged ``/clock``
    steps, foreign publishers) and knows whether it was interrupted or
    heard the end; those join the reader's own counts.
    """
    if recorded is None:
        return audit.verdict()
    _absorb(recorded, audit)
    verdict = audit.verdict()
    late = [r for r in recorded.reasons if r.startswith("incomplete: the world never announced")]
    if late:
        verdict = Verdict(False, verdict.perturbed, late + verdict.reasons, verdict.counts, verdict.authentication)
    return verdict
