"""The brain's parameters (the ``brain:`` section): unit, default, allowed range and meaning of each.

Durations are in iterations (one iteration is ``world.dt`` of simulated
time), distances in metres, speeds in m/s and rad/s. The defaults are the
study's (BRIEF Table 1) and the calibrated ones (docs/calibration.md).
``cruise_speed`` and ``max_turn`` are not parameters of their own: a
robot drives at its body's limits, ``world.max_speed`` and
``world.max_turn``, and the model copies them in.
"""

from __future__ import annotations

from dataclasses import dataclass

from ephem_core.config.params import check_fields, param
from ephem_core.config.world import MAX_SPEED, MAX_TURN
from ephem_core.errors import ConfigError

__all__ = ["EVICTION_POLICIES", "LEARNING_MODES", "BrainConfig"]

EVICTION_POLICIES = ("oldest", "lru", "reject")
# How robots learn from each other (docs/brain.md, "Learning modes"):
# none  no interaction (the NL floor; brain.sharing is false exactly then)
# qra   query-response-action: a received subtree serves one encounter, then is dropped
# qru   query-response-update: the asker grafts the answer (KT-BT)
# eu    eavesdrop-update: qru, and a robot that does not know a colour grafts overheard answers too
# ebu   eavesdrop-buffer-update: qru, and overheard answers go to a buffer, grafted on meeting the colour
LEARNING_MODES = ("none", "qra", "qru", "eu", "ebu")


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
        1.0, "m", "a knowledge message is heard only within this centre-to-centre distance", low=0, low_open=True,
        note="calibrated (was 0.9; 3.3 robot diameters): with the open window a query is answered when a knower "
             "comes this close during its 500 iterations, P = 1 - exp(-density (pi r^2 + 2 r v 5 s)), 60 % in the "
             "reference at r ~ 1 m (1.5 m: 52 responses against 40, Knowledge% at 5k 71 against 64)")
    query_timeout: int = param(500, "iterations", "a query stays open this long; seeing the colour later asks again",
                               low=1, note="the reference logs' value, not tuned")
    query_repeat_period: int = param(
        20, "iterations", "an open, unanswered query is announced again this often, so that a knower coming "
        "within range during its lifetime hears it (20 iterations: <= 11 cm moved)", low=1)
    memory_duration: int | None = param(20000, "iterations", "a learned subtree is forgotten once older than this "
                                        "(null: never)", low=1)
    memory_size: int | None = param(4, "colours", "colours a robot knows at most, innate included (the paper's MX): "
                                    "a robot with k innate colours holds at most memory_size - k learned subtrees "
                                    "(null: no limit)", low=1)
    ask_when_full: bool = param(False, "", "ask also when the learned memory is full (a graft then evicts by "
                                "eviction); false as in the reference, whose logs never show a learned subtree "
                                "replaced")
    eviction: str = param("oldest", "", "which learned subtree a new one replaces when memory is full "
                          "(reject: refuse the new one)", choices=EVICTION_POLICIES)
    check_period: int = param(100, "iterations", "the memory manager checks for expired subtrees this often", low=1)
    walk_turn_period: int = param(
        10, "iterations", "the random walk draws a new turn rate this often", low=1,
        note="calibrated (was 100): shorter = straighter walk, less circling over the same ground, which shortens "
             "NL's tail (10 -> 30: NL 90 % 22175 -> 29375)")
    avoid_distance: float = param(0.4, "m", "another robot closer than this ahead is sidestepped (0: never)", low=0)
    avoid_patience: int = param(200, "iterations", "after sidestepping this many steps in a row, robots ahead are "
                                "ignored for as many steps (robots pass through each other): bounds any hold-up",
                                low=1)
    wall_margin: float = param(0.5, "m", "the random walk turns back to the centre this close to a wall", low=0)
    deliver_radius: float = param(0.75, "m", "a carried target is dropped this close to its zone's centre "
                                  "(must be < world.zone_size / 2)", low=0, low_open=True)
    pick_reach: float = param(0.25, "m", "a pick is commanded this close to a target (must be < world.reach)",
                              low=0, low_open=True)
    link_loss: float = param(0.0, "", "fault injection: fraction of heard knowledge messages dropped "
                             "(docs/robustness.md)", low=0, high=1)
    link_delay: float = param(0.0, "", "fault injection: fraction of heard knowledge messages delayed by "
                              "1..link_max_delay iterations", low=0, high=1)
    link_max_delay: int = param(50, "iterations", "fault injection: the longest delay of a delayed message", low=1)
    cruise_speed: float = param(MAX_SPEED, "m/s", "forward speed when walking, fetching and carrying",
                                low=0, low_open=True, derived_from="world.max_speed")
    max_turn: float = param(MAX_TURN, "rad/s", "turn-rate limit when steering and walking",
                            low=0, low_open=True, derived_from="world.max_turn")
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
        if self.link_loss + self.link_delay > 1.0:
            raise ConfigError(f"brain.link_loss + link_delay: must be <= 1, got {self.link_loss + self.link_delay:g}")
