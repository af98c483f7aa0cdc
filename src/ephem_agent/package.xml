<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ephem_agent</name>
  <version>0.1.0</version>
  <description>The robot brain of ephem: behaviours, behaviour-tree assembly per robot kind, the subtree codec, grafting, the ephemeral memory manager, and the agent node.</description>
  <maintainer email="maintainers@ephem.example.com">ephem maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ephem_interfaces</exec_depend>
  <exec_depend>ephem_core</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- rosdep keys; pip-only dependencies (rosbags) are pinned in requirements.lock -->
  <exec_depend>py_trees</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
