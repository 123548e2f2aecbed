<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_panel</name>
  <version>0.1.0</version>
  <description>The web panel of the eyerobot graph: the seed's GUI in a browser (the drawing plane, the needle from the side, the controller's state and errors, the commands and manual moves), served on localhost by an rclpy node with aiohttp.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>eyerobot_common</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
