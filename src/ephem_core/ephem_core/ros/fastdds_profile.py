"""Fast DDS's memory settings for every ephem process (ROS shell only).

Every robot's knowledge writers are matched with every robot's knowledge
readers: 2 N^2 reliable pairs, each with a proxy on both sides. Fast DDS
preallocates, per proxy, room for the history's ``allocated_samples``
changes (100 by default), and per endpoint a history of as many samples;
at N = 500 that was 13.7 MiB per robot node, most of it preallocated and
never used (a lockstep writer has a handful of unacknowledged messages at
a time). Allocating one sample up front and growing on demand changes no
QoS (depth, reliability and durability still come from ``ephem_core.ros.qos``;
``max_samples`` is untouched) and cut the knowledge endpoints' memory from
about 22 KiB to about 5 KiB per node and further robot (docs/performance.md,
"Memory per robot node"; ``bench/memory_bench.py``).

A process can also bound its readers of named topics (:func:`profile_xml`'s
``bounded_readers``, the recorder's knowledge readers:
``ephem_analysis.record_node.knowledge_reader_bounds``), and match no
writer with a reader of its own (``ignore_local_endpoints``, an agents
process: its host hears its own robots' messages in-process,
``ephem_agent.host_node.AgentsHost.hear_own``).

Fast DDS reads its default profiles from the file named by
``FASTRTPS_DEFAULT_PROFILES_FILE`` when the first participant is created;
:func:`apply` points it at this profile unless the user named a file of
their own (then theirs is used as it is).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Mapping, MutableMapping
from pathlib import Path
from xml.sax.saxutils import escape

__all__ = ["ENV", "PROFILE_XML", "apply", "profile_path", "profile_xml"]

ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.x (Jazzy); 3.x reads FASTDDS_DEFAULT_PROFILES_FILE too
ENV_V3 = "FASTDDS_DEFAULT_PROFILES_FILE"
INITIAL_SAMPLES = 1
# A reliable writer's heartbeat while some reader has not acknowledged a sample: a reader asks for a lost
# sample only when a heartbeat says it exists, so a lost last message of a lockstep step waited for the
# default period, 3 s. Fast DDS sends no periodic heartbeat once all is acknowledged, so a short one costs
# nothing on a clean link (docs/architecture.md, "DDS-coping code": the loss test below DDS).
HEARTBEAT_NS = 100_000_000

_HEAD = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- ephem (ephem_core.ros.fastdds_profile): allocate history and proxy room on demand; a short heartbeat -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="ephem_writer" is_default_profile="true">
      <topic><resourceLimitsQos><allocated_samples>{INITIAL_SAMPLES}</allocated_samples></resourceLimitsQos></topic>
      <times><heartbeatPeriod><sec>{HEARTBEAT_NS // 10**9}</sec><nanosec>{HEARTBEAT_NS % 10**9}</nanosec></heartbeatPeriod></times>
    </data_writer>
    <data_reader profile_name="ephem_reader" is_default_profile="true">
      <topic><resourceLimitsQos><allocated_samples>{INITIAL_SAMPLES}</allocated_samples></resourceLimitsQos></topic>
    </data_reader>
"""
# Fast DDS (2.10 on) matches no writer of this participant with a reader of it: an agents process's robots
# publish the knowledge messages its host reads, and DDS would hand each one back to the process that has it
# already. Per message that costs the robot about 13 us of CPU in its publish (15.6-17.7 against 3.0-3.5 us
# without a reader, bench/publish_cost_bench.py) and the host a take, a code check and a deserialisation
# (docs/performance.md, "A process's own messages"). The ROS graph still shows the host's subscription.
_IGNORE_LOCAL_ENDPOINTS = """    <participant profile_name="ephem_participant" is_default_profile="true">
      <rtps><propertiesPolicy><properties>
        <property><name>fastdds.ignore_local_endpoints</name><value>true</value></property>
      </properties></propertiesPolicy></rtps>
    </participant>
"""
_TAIL = """  </profiles>
</dds>
"""
# A KEEP_ALL reader's history holds every sample not taken yet, up to ``max_samples`` (Fast DDS's default:
# 5000). A reader whose history is full refuses a new sample without acknowledging it, and a reliable
# writer sends it again later: a bound costs time, never a sample. rmw_fastrtps looks up a reader's QoS
# in the profile named after its topic (the resolved ROS name) and then sets history, reliability and
# durability from the rclpy QoS, so such a profile bounds one process's readers of one topic only.
_BOUNDED_READER = """    <data_reader profile_name="{topic}">
      <topic><resourceLimitsQos><max_samples>{samples}</max_samples><allocated_samples>{initial}</allocated_samples></resourceLimitsQos></topic>
    </data_reader>
"""


def profile_xml(bounded_readers: Mapping[str, int] | None = None, ignore_local_endpoints: bool = False) -> str:
    """The profile; ``bounded_readers``: resolved topic name -> the most samples its readers hold untaken;
    ``ignore_local_endpoints``: no writer of the process is matched with a reader of the same process."""
    readers = "".join(_BOUNDED_READER.format(topic=escape(topic, {'"': "&quot;"}), samples=samples,
                                             initial=INITIAL_SAMPLES)
                      for topic, samples in sorted((bounded_readers or {}).items()))
    return _HEAD + readers + (_IGNORE_LOCAL_ENDPOINTS if ignore_local_endpoints else "") + _TAIL


PROFILE_XML = profile_xml()


def profile_path(xml: str = PROFILE_XML) -> Path:
    """The profile as a file (written once per content; a file name per content, so no process reads a half)."""
    digest = hashlib.sha256(xml.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"ephem-fastdds-{digest}.xml"
    if not path.is_file() or path.read_text() != xml:
        fd, partial = tempfile.mkstemp(dir=path.parent, prefix=".ephem-fastdds-", suffix=".xml")
        with os.fdopen(fd, "w") as handle:
            handle.write(xml)
        os.chmod(partial, 0o644)
        os.replace(partial, path)
    return path


def apply(environ: MutableMapping[str, str] | None = None, bounded_readers: Mapping[str, int] | None = None,
          ignore_local_endpoints: bool = False) -> str | None:
    """Point Fast DDS at the profile (before the first node); the path, or None when the user chose a file
    (then none of this profile's settings holds)."""
    env = os.environ if environ is None else environ
    if env.get(ENV) or env.get(ENV_V3):
        return None
    path = str(profile_path(profile_xml(bounded_readers, ignore_local_endpoints)))
    env[ENV] = path
    return path
