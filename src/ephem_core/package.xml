<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ephem_core</name>
  <version>0.1.0</version>
  <description>The typed contracts of ephem: errors, domain vocabulary, message dataclasses, arena, seeding, topics, the config model, and the ROS helpers (QoS, spinning, message conversion).</description>
  <maintainer email="maintainers@ephem.example.com">ephem maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ephem_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- a config NAME is looked up in share/ephem_bringup/config (ephem_core.cli.find_config) -->
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
