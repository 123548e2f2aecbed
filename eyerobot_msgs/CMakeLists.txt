cmake_minimum_required(VERSION 3.16)
project(eyerobot_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PathSample.msg"
  "msg/SampleRequest.msg"
  "msg/TaskDelta.msg"
  "msg/ControllerStatus.msg"
  "srv/StartPath.srv"
  "srv/EnterEye.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

include(${CMAKE_CURRENT_LIST_DIR}/../tools/cmake/wheel_python_includes.cmake)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
