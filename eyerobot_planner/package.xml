<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_planner</name>
  <version>0.1.0</version>
  <description>Path planning for the eyerobot: the seed's shapes (square, circle, heart, custom files), densifying, placement in the eye, the trocar entry plan, and the planner node that serves samples over the request_next_sample handshake.</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>eyerobot_common</exec_depend>
  <exec_depend>eyerobot_kinematics</exec_depend>
  <exec_depend>eyerobot_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
