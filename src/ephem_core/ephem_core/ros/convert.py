"""Conversion between the core's dataclasses and the generated ROS messages.

Outgoing messages are built with ``check_fields=False``: the generated
setters otherwise check every element of every array in Python (about half
of the world's cost per step at 50 robots), and the values here come from
the core's dataclasses, which hold plain ints and floats by construction.

The only module of ephem_agent's core boundary that imports ROS message
classes. Field names are identical on both sides; what differs is the
container types rclpy uses (``array.array`` for variable arrays, numpy
arrays for fixed-size ones), so every value is turned back into a plain
Python int or float here, and the brain sees exactly what the in-process
engine would give it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from geometry_msgs.msg import Twist, Vector3

from ephem_interfaces import msg as ros

from ephem_core import messages as core


def _names(cls: Any) -> tuple[str, ...]:
    return tuple(field.name for field in dataclasses.fields(cls))


# Messages whose fields are their dataclass's (tests/test_messages.py): built from those fields by name.
_OBSERVATION, _STATE, _WORLD_STATE = _names(core.Observation), _names(core.KnowledgeState), _names(core.WorldState)


def query_to_ros(q: core.KnowledgeQuery) -> ros.KnowledgeQuery:
    return ros.KnowledgeQuery(
        check_fields=False, step=q.step, seq=q.seq, query_id=q.query_id, asker=q.asker, x=q.x, y=q.y, colour=q.colour
    )


def query_from_ros(m: ros.KnowledgeQuery) -> core.KnowledgeQuery:
    return core.KnowledgeQuery(m.step, m.seq, m.query_id, m.asker, m.x, m.y, m.colour)


def response_to_ros(r: core.KnowledgeResponse) -> ros.KnowledgeResponse:
    return ros.KnowledgeResponse(check_fields=False, step=r.step, seq=r.seq, query_id=r.query_id, responder=r.responder,
                                 asker=r.asker, x=r.x, y=r.y, colour=r.colour, subtree=r.subtree)


def response_from_ros(m: ros.KnowledgeResponse) -> core.KnowledgeResponse:
    return core.KnowledgeResponse(m.step, m.seq, m.query_id, m.responder, m.asker, m.x, m.y, m.colour, m.subtree)


def knowledge_to_ros(message: core.KnowledgeMessage) -> ros.KnowledgeQuery | ros.KnowledgeResponse:
    if isinstance(message, core.KnowledgeQuery):
        return query_to_ros(message)
    return response_to_ros(message)


def observation_to_ros(o: core.Observation) -> ros.Observation:
    return ros.Observation(check_fields=False, **{name: getattr(o, name) for name in _OBSERVATION})


def observation_from_ros(m: ros.Observation) -> core.Observation:
    return core.Observation(
        step=m.step,
        knowledge_expected=m.knowledge_expected,
        x=m.x,
        y=m.y,
        theta=m.theta,
        carrying=m.carrying,
        carrying_colour=m.carrying_colour,
        target_ids=m.target_ids.tolist(),
        target_colours=list(m.target_colours),
        target_xy=m.target_xy.tolist(),
        robot_xy=m.robot_xy.tolist(),
        knowledge_sent=m.knowledge_sent.tolist(),
    )


def command_to_ros(c: core.Command) -> ros.Command:
    velocity = Twist(check_fields=False, linear=Vector3(check_fields=False, x=c.linear),
                     angular=Vector3(check_fields=False, z=c.angular))
    return ros.Command(check_fields=False, step=c.step, velocity=velocity, action=c.action, target_id=c.target_id,
                       knowledge_sent=c.knowledge_sent, states_published=c.states_published)


def command_from_ros(m: ros.Command) -> core.Command:
    return core.Command(m.step, m.velocity.linear.x, m.velocity.angular.z, m.action, m.target_id, m.knowledge_sent,
                        m.states_published)


def state_to_ros(s: core.KnowledgeState) -> ros.KnowledgeState:
    return ros.KnowledgeState(check_fields=False, **{name: getattr(s, name) for name in _STATE})


def state_from_ros(m: ros.KnowledgeState) -> core.KnowledgeState:
    values = {name: getattr(m, name) for name in _STATE}
    values["learned_at"] = [int(v) for v in m.learned_at]
    return core.KnowledgeState(**values)


def event_to_ros(e: core.WorldEvent) -> ros.WorldEvent:
    return ros.WorldEvent(
        check_fields=False, step=e.step, kind=e.kind, robot=e.robot, other=e.other, target=e.target, colour=e.colour
    )


def event_from_ros(m: ros.WorldEvent) -> core.WorldEvent:
    return core.WorldEvent(m.step, m.kind, m.robot, m.other, m.target, m.colour)


def world_state_to_ros(s: core.WorldState) -> ros.WorldState:
    return ros.WorldState(check_fields=False, **{name: getattr(s, name) for name in _WORLD_STATE})


def world_state_from_ros(m: ros.WorldState) -> core.WorldState:
    return core.WorldState(
        step=m.step,
        robot_pose=m.robot_pose.tolist(),
        carrying=m.carrying.tolist(),
        target_xy=m.target_xy.tolist(),
        target_colours=list(m.target_colours),
        target_status=list(m.target_status),
        delivered=[int(v) for v in m.delivered],
    )
