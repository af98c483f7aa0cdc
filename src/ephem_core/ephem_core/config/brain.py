"""The brain's parameters (the ``brain:`` section): unit, default, allowed range and meaning of each.

Durations are in iterations (one iteration is ``world.dt`` of simulated
time), distances in metres, speeds in m/s and rad/s. The defaults are the
reference simulator's mechanisms with its own numbers, each cited by its
section of KTBT-MECHANISMS.md (the facts read from the KT-BT release; one
Unity unit is 1 cm, docs/calibration.md). None is fitted.
``cruise_speed``, ``max_turn`` and ``dt`` are not parameters of their own:
a robot drives at its body's limits, ``world.max_speed`` and
``world.max_turn``, at the world's iteration ``world.dt``, and the model
copies them in.

``OPEN_WINDOW_MODEL`` holds the options of ephem's earlier model (answers
from any knower in range, no wait or cooldown, forgetting by subtree age,
sensing whatever is in view, smooth steering), so that the two can be
compared: ``brain: {answers: any_knower, wait_iterations: 0, ...}``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ephem_core.config.params import check_fields, param
from ephem_core.config.world import DT, MAX_SPEED, MAX_TURN
from ephem_core.errors import ConfigError

__all__ = ["ANSWER_RULES", "EVICTION_POLICIES", "FORGETTING_RULES", "LEARNING_MODES", "MOTIONS", "OPEN_WINDOW_MODEL",
           "SENSING_RULES", "BrainConfig"]

EVICTION_POLICIES = ("oldest", "lru", "reject")
# How robots learn from each other (docs/brain.md, "Learning modes"):
# none  no interaction (the NL floor; brain.sharing is false exactly then)
# qra   query-response-action: a received subtree serves one encounter, then is dropped
# qru   query-response-update: the asker grafts the answer (KT-BT)
# eu    eavesdrop-update: qru, and a robot that does not know a colour grafts overheard answers too
# ebu   eavesdrop-buffer-update: qru, and overheard answers go to a buffer, grafted on meeting the colour
LEARNING_MODES = ("none", "qra", "qru", "eu", "ebu")
# Who answers a query (docs/brain.md, "The exchange"):
# free_teacher  a robot that is free (not asking, waiting, cooling down or carrying) teaches the first
#               requester in range, lowest robot id first; one teacher per query (KTBT section 2, "Who answers")
# any_knower    every robot in range that knows the colour answers (ephem's open-window rule)
ANSWER_RULES = ("free_teacher", "any_knower")
# When learned knowledge is forgotten:
# idle_walk    after memory_duration consecutive random-walk ticks since the last pickup or learning, all
#              learned colours at once (KTBT section 4, "Forgetting")
# subtree_age  each learned subtree once older than memory_duration (ephem's earlier rule)
FORGETTING_RULES = ("idle_walk", "subtree_age")
# What a robot senses of the targets:
# on_entry  a target is seen when it enters range while sensing is on (KTBT sections 2 and 6, edge-triggered)
# in_view   every target in range, on every step
SENSING_RULES = ("on_entry", "in_view")
# How the body moves and avoids (KTBT section 6, "Motion", "Random walk", "Collision avoidance"):
# reference  turn in place until within 5 degrees, re-aim the walk every 1-5 s, deflect 70-79 degrees
# smooth     ephem's earlier steering, turn-rate walk and sidestep
MOTIONS = ("reference", "smooth")


@dataclass(frozen=True, slots=True)
class BrainConfig:
    """What every robot brain of a trial is configured with."""

    learning_mode: str = param("qru", "", "how robots learn from each other: none (no interaction, the NL floor), "
                               "qra (an answer serves one encounter), qru (the asker grafts the answer, KT-BT), "
                               "eu (qru, and overheard answers are grafted too), ebu (qru, and overheard answers are "
                               "buffered, grafted on meeting the colour); docs/brain.md", choices=LEARNING_MODES)
    buffer_duration: int = param(2000, "iterations", "an overheard subtree stays this long in the ebu buffer", low=1)
    buffer_size: int = param(2, "subtrees", "overheard subtrees (one per colour) the ebu buffer holds at most",
                             low=1)
    comm_range: float = param(
        6.33, "m", "a knowledge message is heard only within this centre-to-centre distance", low=0, low_open=True,
        note="KTBT section 3: the comms sphere of 3 x comsRange = 600 u (comsRange 200) overlaps the other robot's "
             "66 u body box, i.e. centre distance <= 600 + 33 u face on")
    answers: str = param("free_teacher", "", "who answers a query: free_teacher (a free robot teaches the first "
                         "requester in range, lowest robot id first) or any_knower (every knower in range answers)",
                         choices=ANSWER_RULES, note="KTBT section 2, 'Who answers'")
    wait_iterations: int = param(
        501, "iterations", "after asking, teaching or delivering a robot stands still this long (0: no wait)", low=0,
        note="KTBT section 2, 'Window': waitLimit 1000 counted twice per tick")
    cooldown_iterations: int = param(
        500, "iterations", "after the wait a robot walks this long with target sensing off, neither asking nor "
        "teaching (0: no cooldown)", low=0, note="KTBT section 2, 'Window': coolDownLimit 1000, two per tick")
    query_timeout: int = param(501, "iterations", "a query stays open this long (with free_teacher: its wait)",
                               low=1, note="KTBT section 2, 'Window': the query window is the wait")
    query_repeat_period: int = param(
        1, "iterations", "an open, unanswered query is announced again this often, so that a knower coming "
        "within range during its lifetime hears it", low=1,
        note="KTBT section 3: the range list is Unity's trigger state, current on every tick")
    forgetting: str = param("idle_walk", "", "when learned knowledge is forgotten: idle_walk (memory_duration "
                            "consecutive random-walk ticks since the last pickup or learning, all learned colours "
                            "at once) or subtree_age (each learned subtree once older than memory_duration)",
                            choices=FORGETTING_RULES, note="KTBT section 4, 'Forgetting'")
    memory_duration: int | None = param(20000, "iterations", "learned knowledge is forgotten after this long, "
                                        "counted as brain.forgetting says (null: never)", low=1,
                                        note="the shared EL logs' value (KTBT section 4)")
    memory_size: int | None = param(4, "colours", "colours a robot knows at most, innate included (the paper's MX): "
                                    "a robot with k innate colours holds at most memory_size - k learned subtrees "
                                    "(null: no limit)", low=1,
                                    note="KTBT section 4, 'Memory size': the launcher's 4")
    ask_when_full: bool = param(True, "", "ask also when the memory is full (with eviction reject nobody can "
                                "teach it; with another policy a graft evicts)",
                                note="KTBT section 2, 'Trigger': the query test has no room check")
    eviction: str = param("reject", "", "what happens to a new subtree when memory is full: reject (refused, "
                          "nothing evicted) or the learned subtree it replaces (oldest, lru)",
                          choices=EVICTION_POLICIES, note="KTBT section 4, 'Memory size': nothing is evicted")
    sensing: str = param("on_entry", "", "what a robot sees of the targets: on_entry (a target when it enters "
                         "range while sensing is on) or in_view (every target in range, every step)",
                         choices=SENSING_RULES, note="KTBT sections 2 ('Re-ask rules') and 6 ('Pick-up')")
    motion: str = param("reference", "", "steering, random walk and avoidance: reference (turn in place, re-aim "
                        "every 1-5 s, deflect 70-79 degrees) or smooth (ephem's earlier ones)", choices=MOTIONS,
                        note="KTBT section 6, 'Motion', 'Random walk', 'Collision avoidance'")
    check_period: int = param(100, "iterations", "the memory manager checks for expired subtrees this often", low=1)
    walk_turn_period: int = param(
        10, "iterations", "motion smooth: the random walk draws a new turn rate this often", low=1)
    avoid_distance: float = param(1.5, "m", "another robot closer than this is avoided (motion smooth: only "
                                  "ahead; 0: never)", low=0,
                                  note="KTBT section 6, 'Collision avoidance': the 75 u collision spheres overlap")
    avoid_patience: int = param(200, "iterations", "after sidestepping this many steps in a row, robots ahead are "
                                "ignored for as many steps (robots pass through each other): bounds any hold-up",
                                low=1)
    wall_margin: float = param(0.5, "m", "motion smooth: the random walk turns back to the centre this close to a "
                               "wall", low=0)
    wall_avoid_distance: float = param(0.75, "m", "motion reference: a wall whose face is this close to the "
                                       "robot's centre is avoided", low=0,
                                       note="KTBT section 6, 'Collision avoidance': the 75 u collision sphere")
    deliver_radius: float = param(4.9, "m", "a carried target is dropped this close to its zone's centre, per axis "
                                  "with motion reference, as a distance with smooth (must be < world.zone_size / 2)",
                                  low=0, low_open=True,
                                  note="KTBT section 6, 'Delivery': the 90 u zone sphere touches the 800 u inner zone")
    pick_reach: float = param(0.69, "m", "a pick is commanded this close to a target (must be < world.reach)",
                              low=0, low_open=True,
                              note="KTBT section 6, 'Pick-up': a sensed target is picked at once; 1 cm inside "
                                   "world.reach (0.7 m) so that the brain's test never disagrees with the world's "
                                   "by rounding (a target sensed between 0.69 and 0.7 m costs one step of approach)")
    link_loss: float = param(0.0, "", "fault injection: fraction of heard knowledge messages dropped "
                             "(docs/robustness.md)", low=0, high=1)
    link_delay: float = param(0.0, "", "fault injection: fraction of heard knowledge messages delayed by "
                              "1..link_max_delay iterations", low=0, high=1)
    link_max_delay: int = param(50, "iterations", "fault injection: the longest delay of a delayed message", low=1)
    cruise_speed: float = param(MAX_SPEED, "m/s", "forward speed when walking, fetching and carrying",
                                low=0, low_open=True, derived_from="world.max_speed")
    max_turn: float = param(MAX_TURN, "rad/s", "turn-rate limit when steering and walking",
                            low=0, low_open=True, derived_from="world.max_turn")
    dt: float = param(DT, "s", "simulated time of one iteration", low=0, low_open=True, derived_from="world.dt")
    sharing: bool = param(True, "", "whether robots answer and send knowledge queries at all: false exactly when "
                          "learning_mode is none", derived_from="brain.learning_mode")

    def __post_init__(self) -> None:
        # One fact: sharing is learning_mode != none. A direct construction may
        # give either (BrainConfig(sharing=False) is learning mode none).
        if not self.sharing:
            object.__setattr__(self, "learning_mode", "none")
        elif self.learning_mode == "none":
            object.__setattr__(self, "sharing", False)
        check_fields(self, "brain")
        if self.answers == "free_teacher" and self.query_timeout < self.wait_iterations:
            raise ConfigError(f"brain.query_timeout: must be >= wait_iterations ({self.wait_iterations}) with "
                              f"answers free_teacher, got {self.query_timeout}")
        if self.link_loss + self.link_delay > 1.0:
            raise ConfigError(f"brain.link_loss + link_delay: must be <= 1, got {self.link_loss + self.link_delay:g}")


# ephem's earlier model, for comparisons: ``dataclasses.replace(BrainConfig(), **OPEN_WINDOW_MODEL)``
# or the same keys in an experiment file's ``brain:`` section.
OPEN_WINDOW_MODEL: dict[str, object] = {
    "answers": "any_knower", "wait_iterations": 0, "cooldown_iterations": 0, "query_timeout": 500,
    "query_repeat_period": 20, "forgetting": "subtree_age", "ask_when_full": False, "eviction": "oldest",
    "sensing": "in_view", "motion": "smooth", "comm_range": 1.0, "avoid_distance": 0.4, "deliver_radius": 0.75,
    "pick_reach": 0.25,
}
