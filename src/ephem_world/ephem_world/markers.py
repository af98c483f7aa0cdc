"""``/world/markers``: the arena as ``visualization_msgs/MarkerArray``, for RViz2 and Foxglove.

The pure part, :func:`build_markers`, turns a :class:`WorldState` (plus the
robots' knowledge masks and the arena geometry) into plain dicts, one per
marker, so it is tested without rclpy; :func:`to_marker_array` fills the ROS
message from them, and :class:`MarkerPublisher` is the few lines the world
node needs (docs/viewer.md). Neither imports a ROS module before it is
called, so importing this module stays ROS-free.

What is drawn (frame ``map``, z up, every marker in namespace ``ephem/...``):

=================  ===============  ==============================================
namespace          type             what
=================  ===============  ==============================================
``arena``          LINE_STRIP       the arena's outline
``zones``          CUBE (flat)      the four corner zones, in their colours
``targets``        SPHERE_LIST      free targets, one list per colour
``robots``         CYLINDER         one per robot, coloured by how many colours it
                                    knows (grey 0 .. dark purple 4, :data:`KNOWLEDGE_RGB`)
``learned``        SPHERE_LIST      a white dot on robots holding a learned subtree
``carried``        CUBE             the target a robot carries, on top of it
``label``          TEXT_VIEW_FACING step, Knowledge% and targets delivered
=================  ===============  ==============================================

Every array starts with a ``DELETEALL`` marker, so delivered targets vanish.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from ephem_core.arena import ArenaGeometry
from ephem_core.messages import WorldState
from ephem_core.palette import KNOWLEDGE_RGB, TARGET_RGB, innate_mask, knowledge_pct, popcount

if TYPE_CHECKING:  # names for the annotations only: importing this module stays ROS-free
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    from ephem_core.config.trial import TrialSpec
    from ephem_interfaces.msg import KnowledgeState

TOPIC = "world/markers"  # relative, like every ephem topic (ephem_core.topics)
FRAME_ID = "map"  # RViz2's default fixed frame: markers show with no tf at all

# Marker type and action codes of visualization_msgs/Marker.
CUBE, SPHERE, CYLINDER, LINE_STRIP, SPHERE_LIST, TEXT_VIEW_FACING = 1, 2, 3, 4, 7, 9
ADD, DELETEALL = 0, 3

def _marker(ns: str, mid: int, mtype: int, pos: tuple[float, float, float], scale: tuple[float, float, float],
            rgba: tuple[float, float, float, float], **extra: Any) -> dict[str, Any]:
    return {"ns": f"ephem/{ns}", "id": mid, "type": mtype, "action": ADD, "position": pos, "scale": scale,
            "color": rgba, **extra}


def build_markers(
    state: WorldState,
    arena: ArenaGeometry,
    known_masks: Sequence[int] | None = None,
    learned_masks: Sequence[int] | None = None,
    robot_radius: float = 0.15,
) -> list[dict[str, Any]]:
    """The markers of one world state, as plain dicts (see the module doc); first a DELETEALL.

    ``known_masks[i]`` / ``learned_masks[i]``: colour bit masks of robot i
    (all colours held / the learned ones); missing means 0.
    """
    n = len(state.robot_pose) // 3
    known = list(known_masks or []) + [0] * n
    learned = list(learned_masks or []) + [0] * n
    w, h = arena.width, arena.height
    markers: list[dict[str, Any]] = [{"ns": "", "id": 0, "type": CUBE, "action": DELETEALL}]
    outline = [(0.0, 0.0, 0.0), (w, 0.0, 0.0), (w, h, 0.0), (0.0, h, 0.0), (0.0, 0.0, 0.0)]
    markers.append(_marker("arena", 0, LINE_STRIP, (0.0, 0.0, 0.0), (0.05, 0.0, 0.0), (0.1, 0.1, 0.1, 1.0),
                           points=outline))
    for colour in range(4):
        x0, y0, x1, y1 = arena.zone_bounds(colour)
        markers.append(_marker("zones", colour, CUBE, ((x0 + x1) / 2, (y0 + y1) / 2, -0.01), (x1 - x0, y1 - y0, 0.02),
                               (*TARGET_RGB[colour], 0.3)))
    target_size = max(0.12, 1.2 * robot_radius)
    for colour in range(4):
        points = [(state.target_xy[2 * t], state.target_xy[2 * t + 1], target_size / 2)
                  for t, (c, status) in enumerate(zip(state.target_colours, state.target_status, strict=True))
                  if c == colour and status == 0]
        markers.append(_marker("targets", colour, SPHERE_LIST, (0.0, 0.0, 0.0), (target_size,) * 3,
                               (*TARGET_RGB[colour], 1.0), points=points))
    height = 0.2
    dots = []
    for i in range(n):
        x, y = state.robot_pose[3 * i], state.robot_pose[3 * i + 1]
        count = popcount(known[i])
        markers.append(_marker("robots", i, CYLINDER, (x, y, height / 2), (2 * robot_radius, 2 * robot_radius, height),
                               (*KNOWLEDGE_RGB[count], 1.0), robot=i))
        if learned[i] & 0b1111:
            dots.append((x, y, height + 0.02))
        carried = state.carrying[i] if i < len(state.carrying) else -1
        if 0 <= carried < len(state.target_colours):
            markers.append(_marker("carried", i, CUBE, (x, y, height + 0.1), (target_size,) * 3,
                                   (*TARGET_RGB[state.target_colours[carried]], 1.0)))
    markers.append(_marker("learned", 0, SPHERE_LIST, (0.0, 0.0, 0.0), (robot_radius,) * 3, (1.0, 1.0, 1.0, 1.0),
                           points=dots))
    label = (f"step {state.step}   Knowledge {knowledge_pct(known[:n]):.1f} %   "
             f"delivered {sum(state.delivered)}/{len(state.target_colours)}")
    markers.append(_marker("label", 0, TEXT_VIEW_FACING, (w / 2, h + 0.6, 0.5), (0.0, 0.0, max(0.3, h / 25)),
                           (0.1, 0.1, 0.1, 1.0), text=label))
    return markers


def to_marker_array(markers: Sequence[dict[str, Any]], frame_id: str = FRAME_ID) -> MarkerArray:
    """A ``visualization_msgs/MarkerArray`` of :func:`build_markers`' dicts (stamp 0: "latest")."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    array = MarkerArray()
    for spec in markers:
        m = Marker()
        m.header.frame_id = frame_id
        m.ns = spec["ns"]
        m.id = spec["id"]
        m.type = spec["type"]
        m.action = spec["action"]
        if spec["action"] == ADD:
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in spec["position"])
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in spec["scale"])
            m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in spec["color"])
            if "points" in spec:
                m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in spec["points"]]
            if spec["type"] == TEXT_VIEW_FACING:
                m.text = spec.get("text", "")
        array.markers.append(m)
    return array


class MarkerPublisher:
    """The world node's ``/world/markers``: built only while somebody subscribes.

    Knowledge comes from the brains' own state, the latched
    ``/robot_<i>/knowledge/latest`` (innate from the robot kinds until a
    robot's first state): no reader of those is counted by any readiness
    check, so watching a run cannot change when it starts.
    """

    def __init__(self, node: Node, spec: TrialSpec) -> None:
        from visualization_msgs.msg import MarkerArray

        from ephem_interfaces.msg import KnowledgeState

        from ephem_core.ros import qos
        from ephem_core import topics
        self.arena = spec.world.arena
        self.robot_radius = spec.world.robot_radius
        self.innate = [innate_mask(k) for k in spec.kinds]
        self.known = list(self.innate)
        self.publisher = node.create_publisher(MarkerArray, TOPIC, qos.reliable(2))
        for i, name in enumerate(spec.robot_names):
            node.create_subscription(KnowledgeState, topics.knowledge_latest(name), self._state_callback(i),
                                     qos.LATCHED)

    def _state_callback(self, index: int) -> Callable[[KnowledgeState], None]:
        def callback(message: KnowledgeState) -> None:
            self.known[index] = (message.innate_mask | message.learned_mask) & 0b1111

        return callback

    def publish(self, state: WorldState) -> None:
        if self.publisher.get_subscription_count() == 0:
            return
        learned = [k & ~i for k, i in zip(self.known, self.innate, strict=True)]
        self.publisher.publish(to_marker_array(build_markers(state, self.arena, self.known, learned,
                                                             self.robot_radius)))
