<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_control</name>
  <version>0.1.0</version>
  <description>Control of the eyerobot: the delta node, the controller node (delta IK, inverse Jacobian, and tracking with the needle held through the trocar), and the jog CLI.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>eyerobot_common</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>
  <exec_depend>eyerobot_planner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>eyerobot_bringup</test_depend>
  <test_depend>eyerobot_sim</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
