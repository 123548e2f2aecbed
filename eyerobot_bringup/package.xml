<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_bringup</name>
  <version>0.1.0</version>
  <description>Bringing the whole eyerobot graph up: the demo that starts every node, enters the eye, traces a shape, records the run and reports how well it went; experiments in one process, and sweeps of them on worker processes or a Dask cluster.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>eyerobot_common</exec_depend>
  <exec_depend>eyerobot_control</exec_depend>
  <exec_depend>eyerobot_foxglove</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>
  <exec_depend>eyerobot_planner</exec_depend>
  <exec_depend>eyerobot_recording</exec_depend>
  <exec_depend>eyerobot_sim</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
