<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_common</name>
  <version>0.1.0</version>
  <description>The ROS glue every eyerobot node and tool shares: the node graph's topic, service and QoS table, the node main, the parameter declarations, message builders, the names of the status constants, fault injection and test isolation.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>sensor_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
