"""The recorder's knowledge readers hold a bounded number of samples (issue 27, item 10).

Their QoS keeps every sample (``qos.KNOWLEDGE``), so a flood of 1 MB strings
the recorder had not taken yet sat in its memory. ``record`` writes, before
its participant exists, a Fast DDS reader profile named after each resolved
knowledge topic with ``max_samples`` (``record_node.knowledge_reader_bounds``,
``fastdds_profile.profile_xml``): a full reader refuses the next sample,
and the reliable writer sends it again once there is room.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import pytest

from ephem_core.cli import remapped_namespace
from ephem_core.ros import fastdds_profile

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_a_bounded_reader_profile_is_named_after_its_topic_and_keeps_the_defaults():
    root = ElementTree.fromstring(fastdds_profile.profile_xml({"/swarm_a/knowledge/query": 160}))
    readers = {profile.get("profile_name"): profile for profile in root.iter(f"{NS}data_reader")}
    assert set(readers) == {"ephem_reader", "/swarm_a/knowledge/query"}
    limits = readers["/swarm_a/knowledge/query"].find(f"{NS}topic/{NS}resourceLimitsQos")
    assert limits is not None
    assert limits.findtext(f"{NS}max_samples") == "160"
    assert limits.findtext(f"{NS}allocated_samples") == "1"
    assert readers["ephem_reader"].get("is_default_profile") == "true"
    assert fastdds_profile.profile_xml() == fastdds_profile.PROFILE_XML  # every other process: as before


@pytest.mark.parametrize(("ros_args", "namespace"), [
    ([], "/"),
    (["--ros-args", "-r", "__ns:=/swarm_a"], "/swarm_a"),
    (["--ros-args", "--remap", "recorder:__ns:=/swarm_b/"], "/swarm_b"),
    (["--ros-args", "-r", "world:__ns:=/other", "-r", "__ns:=/mine"], "/mine"),  # a rule for another node
    (["--ros-args", "-r", "__ns:=/first", "-r", "__ns:=/second"], "/first"),  # rcl applies the first
    (["--ros-args", "-r", "knowledge/query:=/elsewhere"], "/"),
])
def test_the_namespace_a_node_will_have_is_read_from_its_remap_rules(ros_args, namespace):
    assert remapped_namespace(ros_args, "recorder") == namespace


def test_the_bounds_are_the_hosts_depth_under_the_resolved_names():
    from ephem_analysis.record_node import knowledge_reader_bounds

    assert knowledge_reader_bounds("/", 10) == {"/knowledge/query": 160, "/knowledge/response": 160,
                                                "/knowledge/states": 160}
    assert knowledge_reader_bounds("/swarm_a", 1000) == {"/swarm_a/knowledge/query": 4096,
                                                         "/swarm_a/knowledge/response": 4096,
                                                         "/swarm_a/knowledge/states": 4096}


READER = """
import json, sys, time, rclpy
from ephem_core.ros import fastdds_profile, qos
from std_msgs.msg import String
fastdds_profile.apply(bounded_readers={"/flooded": BOUND})
def rss_mb():
    return next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmRSS")) / 1024
rclpy.init()
node = rclpy.create_node("bounded_reader")
got = []
sub = node.create_subscription(String, "flooded", lambda data: got.append(len(data)), qos.KNOWLEDGE, raw=True)
while sub.get_publisher_count() < 1:
    time.sleep(0.05)
print("matched", flush=True)
before = rss_mb()
sys.stdin.readline()  # the writer has published everything, and waited for acknowledgements
peak = rss_mb()
end = time.monotonic() + 60
while len(got) < COUNT and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
    peak = max(peak, rss_mb())
print(json.dumps({"received": len(got), "growth_mb": peak - before}), flush=True)
"""

WRITER = """
import sys, time, rclpy
from rclpy.duration import Duration
from ephem_core.ros import fastdds_profile, qos
from std_msgs.msg import String
fastdds_profile.apply()
rclpy.init()
node = rclpy.create_node("flooder")
pub = node.create_publisher(String, "flooded", qos.KNOWLEDGE)
while pub.get_subscription_count() < 1:
    time.sleep(0.05)
message = String(data="x" * (1 << 20))
for _ in range(COUNT):
    pub.publish(message)
print("acked" if pub.wait_for_all_acked(Duration(seconds=3)) else "not acked", flush=True)
sys.stdin.readline()  # stay, to send again what the reader refused, until it has everything
"""


def test_a_bounded_reader_holds_its_bound_and_still_gets_every_sample(ros_domain):
    bound, count = 8, 48

    def start(code: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", code.replace("BOUND", str(bound)).replace("COUNT", str(count))],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ros_domain.env)

    reader = start(READER)
    writer = start(WRITER)
    try:
        assert reader.stdout.readline().strip() == "matched"
        # Untaken, the reader can hold only ``bound`` of the 48 samples: the writer cannot see all acknowledged.
        assert writer.stdout.readline().strip() == "not acked"
        reader.stdin.write("go\n")
        reader.stdin.flush()
        result = json.loads(reader.stdout.readline())
    finally:
        for process in (writer, reader):
            process.kill()
            process.wait()
    assert result["received"] == count  # refused samples were sent again: time, not data
    assert result["growth_mb"] < 3 * bound  # unbounded, the history held all 48 MB
