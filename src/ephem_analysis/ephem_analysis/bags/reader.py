"""Read one ephem bag back: messages as dataclasses, and the trial's metrics rows.

Reading uses ``rosbags``' ``AnyReader`` with the definitions stored in the
bag, so no ``.msg`` files (and no ROS install) are needed. The metrics come
from the same :class:`~ephem_analysis.metrics.MetricsAccumulator` that the
``inproc`` engine feeds live, with the robot kinds and the iteration count
taken from the bag's metadata: a complete bag gives exactly the rows that
``run_trial`` returned.

A bag cut short (a recovered bag of a killed recorder) gives rows only up to
the last iteration it fully holds: it holds every message of step ``k - 1``
once it holds the ``/clock`` message of step ``k`` (the writer writes in step
order), so its rows end at ``last /clock step`` (rounded down to the sample
period) and :attr:`TrialResult.complete` is False.

Complete means every step ``0 .. N-1`` is on ``/clock`` (a recorder that
started late misses the first steps, and its bag is not complete). The
verdict (:class:`~ephem_core.integrity.Verdict`) joins what the messages
show (missing steps, robots missing, barrier timeouts, refusals) with what
the recorder saw live (foreign publishers, an interruption), from the bag's
``ephem.integrity``; :attr:`TrialResult.clean` is what the analysis keeps.

Every problem (missing, truncated, corrupt, unfinished or foreign bag) raises
:class:`~ephem_core.errors.BagError` whose message starts with the
bag's path.
"""

from __future__ import annotations

import json
import math
from collections.abc import Container, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ephem_core.errors import BagError
from ephem_core.config.fingerprint import fingerprint
from ephem_core.integrity import TrialAudit, Verdict, merge
from ephem_core.messages import DELIVERY, KnowledgeQuery, KnowledgeResponse, KnowledgeState, WorldEvent, WorldState

from ephem_analysis.bags.digest import TopicDigests
from ephem_analysis.bags.provenance import decode_custom_data
from ephem_analysis.bags.recovery import is_unfinished
from ephem_analysis.bags.types import CLOCK_TYPE, TYPE_DATACLASSES, dt_ns_of, from_ros
from ephem_analysis.metrics import MetricsAccumulator

__all__ = ["STATE_TOPIC", "TrialResult", "iter_messages", "read_bag", "read_info"]

STATE_TOPIC = "/world/state"
# Topics the metrics need (plus /clock and /world/state for length and carrying).
_METRIC_TYPES = {
    "ephem_interfaces/msg/KnowledgeQuery",
    "ephem_interfaces/msg/KnowledgeResponse",
    "ephem_interfaces/msg/KnowledgeState",
    "ephem_interfaces/msg/WorldEvent",
    "ephem_interfaces/msg/WorldState",
    CLOCK_TYPE,
}


@dataclass
class TrialResult:
    path: Path
    spec: dict[str, Any]  # TrialSpec.to_dict() of the trial
    info: dict[str, Any]  # decoded custom_data: version, seed, condition, ...
    rows: list[dict[str, float]]  # MetricsAccumulator rows, every sample_period iterations
    steps: int  # steps recorded (last /clock step + 1)
    complete: bool  # the bag holds every step of spec["iterations"], or every step until its stop condition
    message_count: int
    # robots carrying a target, from /world/state: step -> count (state after that step)
    carrying: dict[int, int] = field(default_factory=dict)
    stopped_early: bool = False  # ended before spec["iterations"] by trial.stop_at_delivered
    verdict: Verdict = field(default_factory=lambda: Verdict(False, False, ["not audited"]))

    @property
    def clean(self) -> bool:
        """Complete and not perturbed: a trial the statistics may use."""
        return self.verdict.clean

    @property
    def condition(self) -> str:
        return str(self.spec.get("condition", "?"))

    @property
    def trial(self) -> int:
        return int(self.spec.get("trial", 0))

    @property
    def name(self) -> str:
        return f"{self.condition}_trial{self.trial:02d}"


def _unfinished_error(path: Path) -> BagError:
    return BagError(
        f"{path}: bag was never closed (no metadata.yaml; its writer was killed or crashed); "
        f"make it readable with `analyze --recover {path}`"
    )


def read_info(path: str | Path) -> dict[str, Any]:
    """The bag's decoded ``custom_data`` (``spec``, ``version``, ...) from its ``metadata.yaml``, cheaply."""
    path = Path(path)
    meta = path / "metadata.yaml"
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not meta.exists():
        if is_unfinished(path):
            raise _unfinished_error(path)
        raise BagError(f"{path}: not a rosbag2 bag folder (no metadata.yaml)")
    try:
        data = yaml.safe_load(meta.read_text(encoding="utf-8"))
        info = data["rosbag2_bagfile_information"]
        decoded = decode_custom_data(info.get("custom_data"))
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as error:
        raise BagError(f"{meta}: unreadable bag metadata ({type(error).__name__}: {error})") from None
    if "spec" not in decoded or not isinstance(decoded["spec"], dict):
        raise BagError(f"{path}: not an ephem bag (no ephem.spec in its custom_data)")
    decoded["bag_version"] = info.get("version")
    decoded["storage_identifier"] = info.get("storage_identifier")
    return decoded


def iter_messages(path: str | Path, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, timestamp ns, dataclass or clock step) for every message, in time order."""
    from rosbags.highlevel import AnyReader

    path = Path(path)
    info = read_info(path)
    dt_ns = dt_ns_of(info["spec"])
    try:
        with AnyReader([path]) as reader:
            connections = [
                c for c in reader.connections
                if (topics is None or c.topic in topics)
                and (c.msgtype in TYPE_DATACLASSES or c.msgtype == CLOCK_TYPE)
            ]
            if not connections:
                return
            for connection, timestamp, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, connection.msgtype)
                yield connection.topic, timestamp, from_ros(connection.msgtype, msg, dt_ns)
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001  rosbags raises many types on broken files
        raise _read_error(path, error) from None


def _read_error(path: Path, error: BaseException) -> BagError:
    text = str(error) or type(error).__name__
    hint = ""
    lowered = text.lower()
    if "magic" in lowered or "truncated" in lowered or "footer" in lowered:
        hint = " (the file is truncated or was not closed)"
    return BagError(f"{path}: cannot read bag: {type(error).__name__}: {text}{hint}")


def read_bag(path: str | Path, sample_period: int = 100) -> TrialResult:
    """Read a bag and compute its metrics rows (see the module doc)."""
    path = Path(path)
    info = read_info(path)
    spec = info["spec"]
    try:
        kinds = list(spec["kinds"])
        iterations = int(spec["iterations"])
    except (KeyError, TypeError, ValueError):
        raise BagError(f"{path}: ephem.spec lacks kinds or iterations") from None
    world = spec.get("world") if isinstance(spec.get("world"), dict) else {}
    audit = TrialAudit(iterations, [f"robot_{i}" for i in range(len(kinds))], int(world.get("state_period", 100)))
    scan = _scan_messages(path, audit, dt_ns_of(spec))
    if not audit.clock_steps:
        raise BagError(f"{path}: bag holds no /clock message, so no complete step")
    steps = _steps_held(audit.clock_steps)
    stopped = steps < iterations and stopped_by_condition(spec, steps, scan.knowledge)
    if stopped:  # the trial ended by its stop condition: complete at `steps`
        audit.iterations = steps
    live = _live_verdict(info)
    verdict = merge(live, audit)
    complete = verdict.complete
    # A complete bag: rows through `iterations`, or through the step its stop
    # condition ended it. A cut one: through the last step whose messages all
    # precede the last /clock held (i.e. `steps - 1`).
    horizon = (steps if stopped else iterations) if complete else max(0, steps - 1)
    metrics = _metrics_of(kinds, horizon, sample_period, scan.knowledge)
    rows = metrics.finish()
    for reason, refused in metrics.refused.items():  # what the metrics would not count is foreign too
        audit.refuse_foreign(reason, refused)
    if metrics.refused:
        verdict = merge(live, audit)  # (the live counts joined the audit once: not added twice)
    verdict = marked_if_edited(verdict, edited_topics(info, scan.digests))
    verdict = marked_if_other_config(verdict, info.get("world_config"), spec)
    complete = complete and verdict.complete
    return TrialResult(path, spec, info, rows, min(steps, iterations), complete, scan.count, scan.carrying, stopped,
                       verdict)


@dataclass
class _Scan:
    """What one pass over a bag's metric topics collected (the audit is fed on the way)."""

    knowledge: list[Any] = field(default_factory=list)  # every message but /clock and /world/state, in order
    carrying: dict[int, int] = field(default_factory=dict)  # step -> robots carrying a target after it
    count: int = 0  # messages read
    digests: TopicDigests = field(default_factory=TopicDigests)  # checked against what the writer stored


def _scan_messages(path: Path, audit: TrialAudit, dt_ns: int) -> _Scan:
    """Read the metric topics once, feeding ``audit``; the knowledge messages are kept, not yet counted.

    The accumulator must know where the bag ends before it is fed (it emits
    a row as soon as a later step's message arrives), so the messages are
    collected first and fed once the last /clock step is known.
    """
    from rosbags.highlevel import AnyReader

    scan = _Scan()
    try:
        with AnyReader([path]) as reader:
            wanted = [c for c in reader.connections if c.msgtype in _METRIC_TYPES]
            for connection, _timestamp, raw in reader.messages(connections=wanted):
                scan.count += 1
                scan.digests.add(connection.topic, raw)
                if connection.msgtype == CLOCK_TYPE:
                    audit.clock(from_ros(CLOCK_TYPE, reader.deserialize(raw, CLOCK_TYPE), dt_ns))
                    continue
                message = from_ros(connection.msgtype, reader.deserialize(raw, connection.msgtype), dt_ns)
                audit.message(connection.topic, message)
                if isinstance(message, WorldState):
                    scan.carrying[message.step] = sum(1 for c in message.carrying if c >= 0)
                else:
                    scan.knowledge.append(message)
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001
        raise _read_error(path, error) from None
    return scan


def _steps_held(clock_steps: Container[int]) -> int:
    """How many steps the bag holds from 0 on without a gap: a stamp far ahead (a forged /clock) or a late
    start cannot stretch the rows."""
    held = 0
    while held in clock_steps:
        held += 1
    return held


def _live_verdict(info: dict[str, Any]) -> Verdict | None:
    """What the recorder saw live (the bag's ``ephem.integrity``); None when it stored nothing."""
    recorded = info.get("integrity")
    try:
        return Verdict.from_dict(json.loads(recorded)) if isinstance(recorded, str) else None
    except (ValueError, TypeError, AttributeError):
        return Verdict(False, True, ["the bag's ephem.integrity is unreadable"])


def _metrics_of(kinds: list[str], horizon: int, sample_period: int, knowledge: list[Any]) -> MetricsAccumulator:
    """The accumulator fed with every message before ``horizon``, in the order read (not yet finished)."""
    metrics = MetricsAccumulator(kinds, horizon, sample_period=sample_period)
    for message in knowledge:
        if message.step >= horizon:
            continue
        if isinstance(message, KnowledgeState):
            metrics.knowledge_state(message)
        elif isinstance(message, (KnowledgeQuery, KnowledgeResponse)):
            metrics.knowledge_message(message)
        elif isinstance(message, WorldEvent):
            metrics.world_event(message)
    return metrics


def marked_if_edited(verdict: Verdict, edited: list[str]) -> Verdict:
    """``verdict``, not complete and perturbed if topics were ``edited``: whatever their messages now
    say, they are not what was recorded."""
    if not edited:
        return verdict
    reason = f"edited: the bytes of {len(edited)} topic(s) differ from what was recorded: " + "; ".join(edited)
    return Verdict(False, True, [reason, *verdict.reasons], verdict.counts, verdict.authentication)


def marked_if_other_config(verdict: Verdict, world_config: Any, spec: dict[str, Any]) -> Verdict:
    """``verdict``, perturbed if the world that ran the trial had another configuration than the bag's
    ``ephem.spec`` (the recorder stores the world's fingerprint; an inproc bag has none)."""
    if not isinstance(world_config, str) or world_config == fingerprint(spec):
        return verdict
    reason = (f"config: the world ran another configuration (fingerprint {world_config}) than this bag's "
              f"ephem.spec ({fingerprint(spec)})")
    return Verdict(verdict.complete, True, [*verdict.reasons, reason], verdict.counts, verdict.authentication)


def edited_topics(info: dict[str, Any], digests: TopicDigests) -> list[str]:
    """The topics whose bytes no longer match the digests the writer stored (none stored: not checked,
    a bag recovered from a killed writer, or one older than the digests)."""
    recorded = info.get("digests")
    if recorded is None:
        return []
    try:
        stored = json.loads(recorded)
    except (TypeError, ValueError):
        return ["ephem.digests (unreadable)"]
    if not isinstance(stored, dict):
        return ["ephem.digests (unreadable)"]
    return digests.changed_topics(stored)


def stopped_by_condition(spec: dict[str, Any], steps: int, messages: list[Any]) -> bool:
    """Whether a bag shorter than its iterations ended by the trial's stop condition.

    The world checks ``trial.stop_at_delivered`` at every multiple of 100
    iterations and ends the trial at the first one it holds; so a bag of
    ``steps`` steps stopped early exactly when ``steps`` is such a multiple
    and the deliveries recorded before it reach the percentage.
    """
    percent = spec.get("stop_at_delivered")
    counts = (spec.get("world") or {}).get("target_counts") or []
    if percent is None or not counts or steps % 100:
        return False
    need = math.ceil(float(percent) / 100.0 * sum(int(c) for c in counts) - 1e-9)
    delivered = sum(1 for m in messages if isinstance(m, WorldEvent) and m.kind == DELIVERY and m.step < steps)
    return delivered >= need
