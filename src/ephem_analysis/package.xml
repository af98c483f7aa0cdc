<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ephem_analysis</name>
  <version>0.1.0</version>
  <description>Recording and analysis of ephem runs: the rosbag2 recorder node, bag reading, metrics, plots and reports.</description>
  <maintainer email="maintainers@ephem.example.com">ephem maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ephem_interfaces</exec_depend>
  <exec_depend>ephem_core</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosdep keys (the versions used are pinned in requirements.lock) -->
  <exec_depend>py_trees</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- rosdep has no Debian-packaged key for these: pip keys (rosdep installs them with pip) -->
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
