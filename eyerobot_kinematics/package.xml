<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eyerobot_kinematics</name>
  <version>0.1.0</version>
  <description>Kinematics of the eyerobot ophthalmic robot in pure Python and numpy (no ROS): DH model, forward and inverse kinematics, Jacobian, PCJM actuator maps, remote-centre-of-motion IK, limits, and the scene geometry (eye, trocar).</description>
  <maintainer email="maintainers@eyerobot.example.com">eyerobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
