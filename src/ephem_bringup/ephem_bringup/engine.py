"""The ``inproc`` backend: the world and every brain stepped in one process.

An in-memory bus applies the lockstep rules of the ROS backend (BRIEF
section 5): knowledge messages sent in step k are delivered to every robot
at step k+1, in canonical order (by sender, then sequence); each brain
applies the communication-range rule itself, exactly as in the agent node.
Every message the ROS system would publish on a recorded topic is handed to
the sinks under the same topic name, so a bag from either backend has the
same content.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from typing import Any, Protocol

from ephem_core import topics
from ephem_agent.brain import Brain
from ephem_agent.hearing import RangeBus
from ephem_core.messages import Command, KnowledgeMessage, KnowledgeQuery, Observation, canonical_order, numbered
from ephem_analysis.metrics import MetricsAccumulator

from ephem_core.config.trial import TrialSpec
from ephem_world.lockstep import WorldRunner



# The sinks get the recorded names (topics.recorded), the names of the ROS
# recorder's bag, in whatever namespace the ROS swarm runs.
CLOCK, QUERY, RESPONSE, EVENTS, STATE = map(topics.recorded, (topics.CLOCK, topics.QUERY, topics.RESPONSE,
                                                              topics.EVENTS, topics.STATE))


def message_topic(message: KnowledgeMessage) -> str:
    return QUERY if isinstance(message, KnowledgeQuery) else RESPONSE


class TrialSink(Protocol):
    """Receives every recorded message of a trial, in step order.

    A sink that also has ``write_step(step, records)`` (the bag writer) gets
    each step's ``(topic, message)`` pairs in one call, in the same order.
    """

    def write(self, topic: str, step: int, message: Any) -> None: ...


StepWriter = Callable[[int, list[tuple[str, Any]]], None]


def step_writer(sink: TrialSink) -> StepWriter:
    """``sink.write_step``, or the same done with ``sink.write`` message by message."""
    write_step: StepWriter | None = getattr(sink, "write_step", None)
    if write_step is not None:
        return write_step

    def one_by_one(step: int, records: list[tuple[str, Any]]) -> None:
        for topic, message in records:
            sink.write(topic, step, message)

    return one_by_one


Progress = Callable[[int, int], None]  # (steps done, steps total)


def make_brains(spec: TrialSpec, robot_seeds: list[int]) -> list[Brain]:
    return [
        Brain(name, kind, spec.brain, spec.arena, seed)
        for name, kind, seed in zip(spec.robot_names, spec.kinds, robot_seeds, strict=True)
    ]


class StepRecords:
    """A step's recorded messages, in the order they arise, handed to the sinks at the end of the step
    (one write_step each: the bag writer then holds its signals and lock once per step, not per message)."""

    def __init__(self, sinks: Iterable[TrialSink]):
        self.writers = [step_writer(sink) for sink in sinks]
        self.records: list[tuple[str, Any]] = []
        self.emit: Callable[[tuple[str, Any]], None] = self.records.append if self.writers else _ignore

    def hand_over(self, step: int) -> None:
        batch = self.records.copy()
        self.records.clear()  # first: a sink that fails is not handed the same messages again
        for write in self.writers:
            write(step, batch)


class Swarm:
    """The brains of one trial, stepped as the agent nodes step them, their messages recorded."""

    def __init__(self, brains: list[Brain], metrics: MetricsAccumulator, emit: Callable[[tuple[str, Any]], None]):
        self.brains = brains
        self.metrics = metrics
        self.emit = emit
        self.knowledge_topic = {brain.name: topics.recorded(topics.knowledge(brain.name)) for brain in brains}
        self.numbers = {brain.name: 0 for brain in brains}  # each robot's next knowledge state number

    def step(self, observations: list[Observation],
             heard: list[list[KnowledgeMessage]]) -> tuple[list[Command], list[KnowledgeMessage]]:
        """Every brain's step: (their commands, the knowledge messages they sent, in canonical order)."""
        metrics, emit, numbers = self.metrics, self.emit, self.numbers  # locals: looked up per robot and message
        outbox: list[KnowledgeMessage] = []
        commands = []
        for brain, observation, messages in zip(self.brains, observations, heard, strict=True):
            # Every list in heard is in canonical order already: the brain need not sort it again.
            command, sent, states = brain.step(observation, messages, ordered=True)
            commands.append(command)
            if states:
                states = numbered(states, numbers[brain.name])  # KnowledgeState.seq, as the ROS shell does
                numbers[brain.name] += len(states)
                for state in states:
                    metrics.knowledge_state(state)
                    emit((self.knowledge_topic[brain.name], state))
            if sent:
                outbox += sent
        for message in outbox:
            metrics.knowledge_message(message)
            emit((message_topic(message), message))
        return commands, outbox

    def close(self) -> None:
        for brain in self.brains:
            brain.close()


def end_step(runner: WorldRunner, step: int, commands: list[Command], metrics: MetricsAccumulator,
             emit: Callable[[tuple[str, Any]], None]) -> None:
    """The world applies the step's commands; its events and (every state_period steps) its state recorded."""
    events, world_state = runner.end(step, commands)
    for event in events:
        metrics.world_event(event)
        emit((EVENTS, event))
    if world_state is not None:
        emit((STATE, world_state))


def run_trial(
    spec: TrialSpec,
    sinks: Iterable[TrialSink] = (),
    progress: Progress | None = None,
    progress_every: int = 1000,
) -> list[dict[str, float]]:
    """Run one trial; returns the metrics rows (every 100 iterations).

    The trial runs ``spec.iterations`` steps, or fewer when its stop
    condition (``trial.stop_at_delivered``) is met: the rows then end at
    that step.
    """
    recorded = StepRecords(sinks)
    emit = recorded.emit
    runner = WorldRunner(spec.world, spec.seed, spec.stop_at_delivered, spec.iterations)
    metrics = MetricsAccumulator(list(spec.kinds), spec.iterations)
    swarm = Swarm(make_brains(spec, runner.robot_seeds), metrics, emit)
    bus = RangeBus(spec.brain)
    inbox: list[KnowledgeMessage] = []
    step = 0
    try:
        for step in range(spec.iterations):
            emit((CLOCK, step))
            observations = runner.begin(step, len(inbox))
            inbox = canonical_order(inbox)
            commands, outbox = swarm.step(observations, bus.heard_by(observations, inbox))
            end_step(runner, step, commands, metrics, emit)
            recorded.hand_over(step)
            inbox = outbox
            if progress is not None and (step + 1) % progress_every == 0:
                progress(step + 1, spec.iterations)
            if runner.finished(step):
                metrics.iterations = step + 1  # stopped early by its stop condition: the rows end here
                break
    except BaseException:
        # A step cut short (an error, ^C) still hands over what it recorded,
        # as it did when every message went to the sinks at once.
        if recorded.records:
            with contextlib.suppress(Exception):
                recorded.hand_over(step)
        raise
    finally:
        swarm.close()
    return metrics.finish()


def _ignore(record: tuple[str, Any]) -> None:
    """emit() of a trial without sinks."""
