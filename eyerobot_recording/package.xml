<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_recording</name>
  <version>0.1.0</version>
  <description>Recording and reading runs: the recorder node that writes every topic into a rosbag2-compatible MCAP bag, bag reading with recovery of damaged files, info and CSV export, the run report and its plot, and the eyerobot-bag CLI.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eyerobot_common</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>

  <test_depend>builtin_interfaces</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
