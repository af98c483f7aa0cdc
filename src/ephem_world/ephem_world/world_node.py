"""The ROS shell of the world: publishes each step, waits for every command, applies them.

Lockstep (docs/lockstep.md), step k:
1. publish ``/clock`` (k * dt) and every robot's observation for step k,
   which states how many knowledge messages were sent in step k-1;
2. collect the commands of step k; a robot that has not answered within
   ``command_timeout`` seconds is logged, treated as idle (the world core
   records a ``ROBOT_MISSING`` event) and no longer waited for, until a
   command from it arrives again (``ROBOT_REJOINED``);
3. apply the commands through the same :class:`WorldRunner` as the engine,
   publish events and, every ``state_period`` steps, the world state.
"""

from __future__ import annotations

import json
import sys
import time

from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ephem_core import topics, validation
from ephem_core.cli import ACK_WAIT, COMMAND_TIMEOUT, TRANSPORTS
from ephem_core.config.fingerprint import fingerprint
from ephem_core.config.trial import TrialSpec
from ephem_core.integrity import trial_end_text
from ephem_core.messages import Command
from ephem_core.ros import auth, convert, graph, qos
from ephem_core.ros.params import declare_read_only
from ephem_core.ros.spin import wait_all_acked
from ephem_interfaces import msg as ros

from ephem_world.lockstep import WorldRunner
from ephem_world.markers import MarkerPublisher
from ephem_world.transport_node import make_transport


TICK = 0.02  # s between two looks at the step's deadline
# A tick this late means the world itself was not running (a blocked publish, a stopped process): the robots'
# commands that arrived meanwhile wait in the executor's queue, behind this tick. It then ends no step: the
# next tick, a TICK later, comes after them. (The seen cause: Fast DDS removing a SIGKILLed process's
# participant held every process of the trial for 2-2.5 s under load, tests/robustness/test_dead_robots.py.)
FROZEN = 0.5


def step_overdue(now: float, step_started: float, previous_tick: float, command_timeout: float) -> bool:
    """Whether a tick at ``now`` ends the step for the robots still missing (monotonic seconds)."""
    return now - step_started > command_timeout and now - previous_tick <= FROZEN


class WorldNode(Node):
    def __init__(
        self,
        spec: TrialSpec,
        command_timeout: float = COMMAND_TIMEOUT,
        start_timeout: float = 60.0,
        wait_for_recorder: bool = False,
        progress_every: int = 1000,
        recorders: int = 1,
        transport: str = TRANSPORTS[0],
        key: bytes | None = None,
    ):
        super().__init__("world")
        # Node.get_logger is unannotated, and mypy takes a call through ``self`` for this class's own.
        self.logger: RcutilsLogger = Node.get_logger(self)
        config = spec.to_dict()
        held = fingerprint(config)  # what the recorders' ready must name too
        declare_read_only(self, config)  # ros2 param get /world brain.comm_range
        # Before step 0, latched: agents and recorder refuse to start with another configuration.
        self.pub_config = auth.SignedPublisher(self.create_publisher(ros.TrialConfig, topics.CONFIG, qos.LATCHED), key)
        self.pub_config.publish(ros.TrialConfig(fingerprint=held,
                                                config=json.dumps(config, sort_keys=True, default=str)))
        self.spec = spec
        self.names = spec.robot_names
        self.n = len(self.names)
        self.runner = WorldRunner(spec.world, spec.seed, spec.stop_at_delivered, spec.iterations)
        self.command_timeout = command_timeout
        self.start_timeout = start_timeout
        self.recorders = recorders  # how many recorder nodes to wait for (tests run several)
        self.recorders_ready = graph.RecordersReady(self, held, key) if wait_for_recorder else None
        self.progress_every = progress_every
        self.dt_ns = int(round(spec.world.dt * 1e9))

        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, qos.RECORDED)
        # Signed with the trial key (ephem_core.trial_key; None: unauthenticated), as are the observations.
        self.pub_events = auth.SignedPublisher(self.create_publisher(ros.WorldEvent, topics.EVENTS, qos.RECORDED), key)
        self.pub_state = auth.SignedPublisher(self.create_publisher(ros.WorldState, topics.STATE, qos.RECORDED), key)
        self.pub_status = auth.SignedPublisher(self.create_publisher(ros.TrialStatus, topics.STATUS, qos.LATCHED), key)
        self.markers = MarkerPublisher(self, spec)  # /world/markers for RViz2 / Foxglove (docs/viewer.md)
        self.refused: dict[str, int] = {}  # commands refused, by reason
        self.transport = make_transport(transport, self, self.names, self.on_commands,
                                        recorders if wait_for_recorder else 0, key, self.refuse)

        self.step = -1
        self.commands: list[Command | None] = [None] * self.n
        # Per robot, from its commands: the KnowledgeStates it has published, the step of its last one, and
        # its knowledge messages, announced at the end: the recorder checks that it holds them all.
        self.published = [(0, -1, 0)] * self.n
        self.waiting_for = 0
        self.nobody_present = False  # every robot is missing in this step
        self.missing = [False] * self.n
        self.step_started = 0.0
        self.created = time.monotonic()
        self.started_at = 0.0
        self.done = False
        self.timeouts = 0  # robots declared missing: each makes the run depart from lockstep
        self.failed = ""
        self.said_waiting = False
        self.last_tick = time.monotonic()
        self.create_timer(TICK, self.on_timer)

    # -------------------------------------------------------------- start-up

    def graph_ready(self) -> bool:
        """Every robot is connected, and so are the recorders if expected.

        A recorder counts once it has announced itself ready (``graph.RecordersReady``): its readers
        have matched every writer of the trial, and it holds this world's configuration. Any other
        reader (a viewer, a rogue, ``ros2 topic echo``) does not stand in for it. DDS matches each
        end on its own: the world's writers must have matched the recorders' readers too.
        """
        if not self.transport.ready():
            return False
        if self.recorders_ready is not None:
            publishers = (self.pub_events, self.pub_state, self.pub_clock)
            if (len(self.recorders_ready.ready) >= self.recorders
                    and min(p.get_subscription_count() for p in publishers) >= self.recorders):
                return True
            if not self.said_waiting:
                self.said_waiting = True
                print(f"robots connected; waiting for {self.recorders} recorder(s) to say {topics.RECORDER_READY}",
                      file=sys.stderr, flush=True)
            return False
        return True

    def on_timer(self) -> None:
        now = time.monotonic()
        previous_tick, self.last_tick = self.last_tick, now
        if self.done:
            return
        if self.step < 0:
            if self.graph_ready():
                self.started_at = now
                self.logger.info(f"{self.n} robots connected; starting {self.spec.iterations} iterations")
                self.begin_step(0, [0] * self.n)
            elif now - self.created > self.start_timeout:
                on = f"on {graph.where(self)} within {self.start_timeout:g} s"
                self.failed = f"robots did not connect {on} ({self.transport.waiting_for()})"
                if self.recorders_ready is not None and self.transport.ready():
                    ready = len(self.recorders_ready.ready)
                    self.failed = f"{ready} of {self.recorders} recorder(s) said {topics.RECORDER_READY} {on}"
                self.failed += auth.key_mismatch()
                self.logger.error(self.failed)
                self.done = True
            return
        waiting = self.waiting_for or self.nobody_present
        if waiting and step_overdue(now, self.step_started, previous_tick, self.command_timeout):
            self.end_step()

    # -------------------------------------------------------------- lockstep

    def begin_step(self, step: int, knowledge_sent: list[int]) -> None:
        self.step = step
        self.commands = [None] * self.n
        self.waiting_for = sum(1 for m in self.missing if not m)
        batch = self.runner.sense(step, sum(knowledge_sent))
        batch.knowledge_sent = knowledge_sent
        self.transport.publish(batch)
        # /clock after the observations: the robots, who wait for those, get
        # them first; /clock is for the recorder and the per-robot transport.
        clock = Clock()
        stamp = step * self.dt_ns
        clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
        self.pub_clock.publish(clock)
        # The robots' time starts once they can have the observations: a publish that blocks (Fast DDS
        # removing a dead process's participant held the world for 2 s under load) is not theirs.
        self.step_started = time.monotonic()
        # With every robot missing the step lasts command_timeout (ended by the
        # timer): the world keeps stepping, slowly enough for robots to come
        # back, and never recurses begin_step -> end_step -> begin_step.
        self.nobody_present = self.waiting_for == 0

    def on_commands(self, commands: list[tuple[int, Command]]) -> None:
        """Commands that arrived together (one robot's, or an agents process's batch): taken, then the step may end.

        All of a batch first: ending the step at its first rejoining robot
        would make the rest of the batch late, and they would never rejoin.
        """
        complete = False
        # One check for the batch; only if it finds something is each command checked (and refused) alone.
        checked = validation.commands_clean([command for _, command in commands], self.step, self.n)
        for index, command in commands:
            complete = self.take_command(index, command, checked) or complete
        if complete:
            self.end_step()

    def take_command(self, index: int, command: Command, checked: bool = False) -> bool:
        """Keep ``command``; True when the step is complete with it.

        ``checked``: ``validation.command_problem`` is known to find nothing in it (``commands_clean``).
        """
        if command.step != self.step or self.commands[index] is not None or self.done:
            return False  # late, duplicate or after the end
        problem = "" if checked else validation.command_problem(command, self.step, self.n)
        if problem:  # e.g. knowledge_sent=1000 would make every robot wait for messages nobody sent
            self.refuse(problem, f" for {self.names[index]}")
            return False
        self.commands[index] = command
        states, step, sent = self.published[index]
        if command.states_published != states:
            states, step = command.states_published, command.step
        self.published[index] = (states, step, sent + command.knowledge_sent)
        if self.missing[index]:
            # The world core emits ROBOT_REJOINED when it sees the command.
            self.missing[index] = False
            self.logger.info(f"{self.names[index]} rejoined at step {self.step}")
            return self.nobody_present
        self.waiting_for -= 1
        return self.waiting_for == 0

    def refuse(self, reason: str, whose: str = "") -> None:
        """A command (or command batch) refused: counted by reason, logged once per reason."""
        self.refused[reason] = self.refused.get(reason, 0) + 1
        if self.refused[reason] == 1:
            self.logger.warning(f"refused a command{whose}: {reason}")

    def end_step(self) -> None:
        step = self.step
        for i, command in enumerate(self.commands):
            if command is None and not self.missing[i]:
                # The world core emits ROBOT_MISSING when it gets None for a robot.
                self.missing[i] = True
                self.timeouts += 1
                self.logger.warning(f"{self.names[i]} sent no command for step {step}; treated as idle")
        self.waiting_for = 0
        self.nobody_present = False
        events, state = self.runner.end(step, self.commands)
        for event in events:
            self.pub_events.publish(convert.event_to_ros(event))
        if state is not None:
            self.pub_state.publish(convert.world_state_to_ros(state))
            self.markers.publish(state)
        sent = [c.knowledge_sent if c is not None else 0 for c in self.commands]
        if (step + 1) % self.progress_every == 0:
            rate = (step + 1) / max(1e-9, time.monotonic() - self.started_at)
            print(f"progress {step + 1}/{self.spec.iterations} {rate:.0f} it/s", file=sys.stderr, flush=True)
        stopped = self.runner.finished(step)  # the trial's stop condition: it ends early
        if step + 1 >= self.spec.iterations or stopped:
            self.done = True
            note = "" if not self.timeouts else f"; {self.timeouts} command timeouts: not a deterministic run"
            if stopped:
                note += f"; stopped: {self.spec.stop_at_delivered:g} % of the targets delivered"
            seconds = time.monotonic() - self.started_at
            self.logger.info(f"trial finished after {step + 1} iterations{note}")
            print(f"finished {step + 1} iterations in {seconds:.3f} s, {(step + 1) / seconds:.1f} it/s",
                  file=sys.stderr, flush=True)
            if self.refused:
                print(f"refused commands: {json.dumps(self.refused, sort_keys=True)}", file=sys.stderr, flush=True)
            self.announce_end(step + 1)
            return
        self.begin_step(step + 1, sent)

    def announce_end(self, steps: int) -> None:
        """Tell agents and recorder the trial is over after ``steps`` steps (they exit on it); wait until they have it."""
        # With the commands it refused (a forged batch's bad code, ...): the recorder puts them in the verdict.
        end = trial_end_text(steps, self.timeouts, self.spec.iterations, self.refused, self.published)
        self.pub_status.publish(ros.TrialStatus(data=end))
        # Reliable data a reader has not acknowledged dies with its writer: a recorder
        # lagging behind a flood would lose the last steps if the world exited now.
        # One bound for all four publishers (ACK_WAIT in all, not each).
        wait_all_acked([self.pub_clock, self.pub_events, self.pub_state, self.pub_status], ACK_WAIT)
