cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

# tf2_msgs/msg/TFMessage, the type of /tf and /tf_static, built here because the
# PyPI wheels of ROS 2 Jazzy have no tf2_msgs. The same package name, type name and
# fields as ROS 2's own tf2_msgs give the same type hash (RIHS01, computed from the
# type's name and fields, not its comments), so RViz, Foxglove and tf2 read it as
# theirs. Only TFMessage: the graph needs no other tf2_msgs type.

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

include(${CMAKE_CURRENT_LIST_DIR}/../tools/cmake/wheel_python_includes.cmake)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
