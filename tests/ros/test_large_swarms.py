"""What large swarms need: ephem's Fast DDS profile (ephem_core.ros.fastdds_profile)."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import pytest

from ephem_core.ros import fastdds_profile

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_the_profile_allocates_one_sample_up_front_for_every_writer_and_reader():
    env: dict[str, str] = {}
    path = fastdds_profile.apply(env)
    assert path is not None
    assert env[fastdds_profile.ENV] == path
    root = ElementTree.parse(path).getroot()
    for kind in ("data_writer", "data_reader"):
        (profile,) = root.iter(f"{NS}{kind}")
        assert profile.get("is_default_profile") == "true"
        assert profile.findtext(f"{NS}topic/{NS}resourceLimitsQos/{NS}allocated_samples") == "1"
        # depth, reliability and durability stay those of ephem_core.ros.qos
        assert f"{NS}qos" not in [child.tag for child in profile]


def test_a_profile_file_of_the_users_own_is_left_alone(tmp_path):
    for name in (fastdds_profile.ENV, fastdds_profile.ENV_V3):
        env = {name: str(tmp_path / "mine.xml")}
        assert fastdds_profile.apply(env) is None
        assert env == {name: str(tmp_path / "mine.xml")}


@pytest.mark.subprocess
def test_every_ephem_process_points_fast_dds_at_the_profile_before_its_first_node():
    code = ("import os; from ephem_core.ros import spin; spin.init('probe', []); "
            "import rclpy; from rclpy.node import Node; Node('probe', start_parameter_services=False); "
            "print(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])")
    env = {k: v for k, v in os.environ.items() if k not in (fastdds_profile.ENV, fastdds_profile.ENV_V3)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env,
                         stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(fastdds_profile.profile_path())
