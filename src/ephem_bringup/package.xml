<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ephem_bringup</name>
  <version>0.1.0</version>
  <description>The orchestration of ephem: the in-process engine, the swarm launcher and the sweep runner; the one package that imports all the others.</description>
  <maintainer email="maintainers@ephem.example.com">ephem maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ephem_core</exec_depend>
  <exec_depend>ephem_agent</exec_depend>
  <exec_depend>ephem_world</exec_depend>
  <exec_depend>ephem_analysis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/: ros2 launch ephem_bringup swarm.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
